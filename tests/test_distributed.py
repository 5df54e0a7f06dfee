"""Several training processes as one run (``distributed.*``, jax.distributed; README "Several hosts"):
two processes of one CPU device each train exactly as one process on two CPU devices does (the same
per-device batches), process 0 alone writes the run folder, the wall-clock decisions (time limit,
checkpoint interval) are process 0's, and the checkpoints both wrote resume in two processes again.

Both processes run on this machine (gloo collectives over localhost), in subprocesses: JAX joins
its processes before its backend starts."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from benchmarks.processes import launch

ARGS = ["seeds=3", "episodes=30", "chunk=40", "progress=false", "cpu_devices=1"]


def _env(cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    return dict(env, JAX_PLATFORMS="cpu", JAX_COMPILATION_CACHE_DIR=str(cache),
                JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")


def train(cache: Path, *args, processes: int = 1) -> list[subprocess.CompletedProcess]:
    """scripts/train.py with ``args`` in ``processes`` processes joined over localhost."""
    return launch(list(args), processes, env=_env(cache), timeout=300)


def tables(run: Path) -> dict:
    return {f: (run / f).read_text() for f in ("returns.csv", "lengths.csv", "outcomes.csv", "learners.csv")}


@pytest.mark.slow
def test_two_processes_train_and_resume_as_one_process_on_two_devices(tmp_path, xla_cache):
    [one] = train(xla_cache, *ARGS, "cpu_devices=2", f"out={tmp_path}", "name=one")
    assert one.returncode == 0, one.stderr
    # a time limit stops both processes after their first chunk (process 0's clock), with a checkpoint
    # after every chunk (the 0 s interval is also process 0's); then two processes resume the run
    first = train(xla_cache, *ARGS, f"out={tmp_path}", "name=two", "time_limit_s=0.001", "checkpoint.every_chunks=1",
                  "checkpoint.min_interval_s=0", "progress=true", processes=2)  # the bar's stats: collectives
    assert [p.returncode for p in first] == [0, 0], [p.stderr[-2000:] for p in first]
    two = tmp_path / "two"
    stopped = json.loads((two / "summary.json").read_text())
    assert stopped.get("stopped_by_time_limit") and stopped["chunks"] == 1
    assert stopped["machine"]["processes"] == 2 and stopped["machine"]["devices"] == 2
    assert "run folder:" in first[0].stdout and "run folder:" not in first[1].stdout  # process 0 reports
    second = train(xla_cache, f"resume={two}", "progress=false", processes=2)
    assert [p.returncode for p in second] == [0, 0], [p.stderr[-2000:] for p in second]
    assert "resuming" in second[0].stderr and "resuming" not in second[1].stderr  # process 0's info line
    assert tables(two) == tables(tmp_path / "one")  # bit for bit: the same per-device batches
    cfg = yaml.safe_load((two / "config.yaml").read_text())
    assert cfg == yaml.safe_load((tmp_path / "one" / "config.yaml").read_text()) and cfg["cpu_devices"] == 2
    summary = json.loads((two / "summary.json").read_text())
    assert summary["resumed_from_chunk"] == 1 and summary["checkpoints"][-1] == summary["chunks"]
    assert (two / "map.png").is_file() and not list(two.glob("*.tmp"))


@pytest.mark.slow
def test_process_0_refusing_the_run_folder_stops_every_process(tmp_path, xla_cache):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "returns.csv").write_text("")
    procs = train(xla_cache, *ARGS, f"out={tmp_path}", "name=taken", processes=2)
    assert [p.returncode for p in procs] == [2, 2]
    assert "already exists" in procs[0].stderr.strip().splitlines()[-1]
    assert "process 0 could not start the run folder" in procs[1].stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("args, words", [
    (["distributed.coordinator=host0"], "distributed.coordinator must be HOST:PORT"),
    (["distributed.coordinator=host0:1234", "distributed.processes=2"], "needs distributed.processes and "
                                                                         "distributed.process_id"),
])
def test_bad_distributed_options_are_one_line_errors_before_jax_starts(args, words, tmp_path, xla_cache):
    [p] = train(xla_cache, *args, f"out={tmp_path}")
    assert p.returncode == 2 and words in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_distributed_options_outside_the_training_command_are_refused():
    """In-process (here: one process), ``distributed.*`` cannot join anything: refused, not ignored."""
    from wfjax.cli.config import ConfigError
    from wfjax.cli.train import configure

    with pytest.raises(ConfigError, match=r"^distributed.processes=2 but this is one of 1 processes"):
        configure(["distributed.coordinator=localhost:1", "distributed.processes=2", "distributed.process_id=0"])
    with pytest.raises(ConfigError, match=r"^distributed.processes must be an integer or null, got 'abc'$"):
        configure(["distributed.processes=abc"])
