"""A pytest plugin that records each test's wall time and CPU seconds (its own process's and its
waited-for children's, so the figure hardly depends on what else the machine runs) as one JSON line
per test, in ``$WFJAX_TEST_TIMES`` (default ``test_times.jsonl``). The slow tier (``@pytest.mark.slow``)
was chosen from these numbers: the test functions with the most CPU seconds, until the rest fitted
about 250 CPU seconds.

    WFJAX_TEST_TIMES=fast.jsonl python -m pytest -q -n 2 --dist loadgroup -p benchmarks.test_times
"""
import json
import os
import resource
import time

import pytest

OUT = os.environ.get("WFJAX_TEST_TIMES", "test_times.jsonl")


def _cpu() -> tuple[float, float]:
    """CPU seconds (user + system) of this process and of its waited-for children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Set-up, call and tear-down of one test, timed (its fixtures' first use included)."""
    (own0, kids0), t0 = _cpu(), time.perf_counter()
    yield
    own1, kids1 = _cpu()
    rec = {"id": item.nodeid, "wall": time.perf_counter() - t0, "cpu": own1 - own0, "child": kids1 - kids0,
           "slow": item.get_closest_marker("slow") is not None}
    with open(OUT, "a") as f:
        f.write(json.dumps(rec) + "\n")
