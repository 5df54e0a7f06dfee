"""Fuzz test of the ``key=value`` config layer (issue 14): random overrides, valid keys with values
of the wrong type or range and unknown keys, give either a valid configuration or a one-line
:class:`~wfjax.cli.config.ConfigError`, never another exception, and never a numpy RuntimeWarning (a
value that overflows its float32 or int32 on the way into the loop is refused). Nothing is compiled
or written."""

from __future__ import annotations

import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wfjax.cli.train import configure
from wfjax.cli.config import ConfigError

# every key of configs/config.yaml and of the nav task / method files reachable by an override
KEYS = ["seeds", "seed", "episodes", "chunk", "name", "progress", "time_limit_s", "bf", "devices", "cpu_devices",
        "pad", "overwrite", "on_nonfinite", "method", "task",
        *(f"learner.{k}" for k in ("gamma", "lam", "alpha0", "alpha_decay", "alpha_min", "tau0", "tau_decay", "tau_min")),
        *(f"sweep.{k}" for k in ("gamma", "lam", "alpha0", "tau0")),
        "checkpoint.enabled", "checkpoint.every_episodes", "checkpoint.every_chunks", "checkpoint.keep",
        "checkpoint.min_interval_s",
        *(f"loop.{k}" for k in ("sync_actions", "finish_action", "bootstrap_terminal", "select_before_update",
                                "decide_fraction", "decide_passes", "microbatch")),
        "method.C", "method.eps", "method.Fn", "method.norm", "method.dn_floor", "method.interval_ranges",
        "method.interval_unit_from", "method.abbreviate", "method.grad_clip", "method.trace_max",
        "task.env.step_cost", "task.env.max_time", "task.env.goal_radius", "task.env.start",
        # whole sections, and keys added with hydra's "+"
        "learner", "loop", "checkpoint", "sweep", "task.env", "task.bf", "+learner.foo", "++seeds", "+foo"]

SCALARS = st.one_of(
    st.integers(-10**12, 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["true", "false", "null", "", "nan", "inf", "-inf", ".inf", "1e6", "-0", "0", "1", "2",
                     "2147483648", "1e39", "1e-39", "dcob", "wf", "wfdcob", "l2", "max", "eig", "auto", "stop",
                     "drop", "[]", "{}", "[[0.1]]",
                     "[[0.1,0.5]]", "[0.1,-1]", "'x'", "\"\"", "/nonexistent.dat", "../x", "a/b"]),
    st.text(string.ascii_letters + string.digits + "_-.,[]{}:'\" /\\$%@!?#", max_size=12),
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3).map(lambda v: "[" + ",".join(v) + "]"))
UNKNOWN = st.text(string.ascii_lowercase + "_.", min_size=1, max_size=10).filter(
    lambda k: k.strip(".") == k and ".." not in k and k.split(".")[0] not in {x.split(".")[0] for x in KEYS})
OVERRIDE = st.one_of(st.tuples(st.sampled_from(KEYS), VALUES), st.tuples(UNKNOWN, VALUES)).map(lambda kv: "=".join(kv))

BASE = ["seeds=2", "episodes=3", "progress=false", "out=/tmp/wfjax-fuzz-never-written", "name=x"]


def _config_or_one_line_error(overrides):
    try:
        run, opts, ckpt = configure(BASE + overrides)
    except ConfigError as e:
        msg = str(e)
        assert msg and "\n" not in msg, repr(msg)
        return
    assert run.n >= 1 and run.loop.episodes >= 1 and opts.on_nonfinite in ("stop", "drop")
    assert not run.dir.exists()


FUZZ = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.slow
@pytest.mark.filterwarnings("error::RuntimeWarning")
@settings(max_examples=40, **FUZZ)  # ~0.2 s per example (hydra composes the config each time)
@given(st.lists(OVERRIDE, min_size=1, max_size=3))
def test_overrides_give_a_config_or_a_one_line_config_error(overrides):
    _config_or_one_line_error(overrides)


@pytest.mark.slow
@pytest.mark.filterwarnings("error::RuntimeWarning")
@settings(max_examples=400, **FUZZ)
@given(st.lists(OVERRIDE, min_size=1, max_size=3))
def test_many_overrides_give_a_config_or_a_one_line_config_error(overrides):
    _config_or_one_line_error(overrides)
