"""Live metrics (``log.*``, docs/live_metrics.md): TensorBoard event files whose scalars are the run's
own logs (returns.csv, lengths.csv, outcomes.csv), per setting for a sweep, without changing what is
trained; plain progress lines when stderr is not a terminal; a one-line error without tensorboardX."""

from __future__ import annotations

import io
import json
import re
import sys

import numpy as np
import pytest

from wfjax.cli.train import train_main
from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_SUCCESS, OUTCOME_TIMEOUT
from wfjax.io.reporting import read_table
from wfjax.train import hostloop
from test_sweep import SMALL, VALUES, trained  # noqa: F401 (trained: the same sweep without live metrics)

pytest.importorskip("tensorboardX")

SWEEP = SMALL + [f"sweep.tau0=[{VALUES[0]},{VALUES[1]}]"]


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """The sweep of tests/test_sweep.py trained by the command with TensorBoard logging and plain
    progress lines at every chunk (capsys-like capture: stderr is not a terminal)."""
    out = tmp_path_factory.mktemp("live")
    err, std = io.StringIO(), io.StringIO()
    old = sys.stderr, sys.stdout
    sys.stderr, sys.stdout = err, std
    try:
        code = train_main(SWEEP + ["log.tensorboard=true", "log.progress_every_s=0", "checkpoint.enabled=false",
                                   f"out={out}", "name=run"])
    finally:
        sys.stderr, sys.stdout = old
    assert code == 0, err.getvalue()
    return out / "run", err.getvalue(), std.getvalue()


@pytest.mark.slow
def test_tensorboard_scalars_are_the_logged_episodes(logged, trained):  # noqa: F811
    from wfjax.io.tensorboard import read_scalars

    path, _, _ = logged
    assert list(path.glob("events.out.tfevents.*")), "no event file in the run folder"
    # live metrics change nothing: the same learners as the sweep trained without them
    plain, _ = trained("sweep")
    assert (path / "returns.csv").read_text() == (plain / "returns.csv").read_text()
    r, ln, oc = (read_table(path / f) for f in ("returns.csv", "lengths.csv", "outcomes.csv"))
    E = r.shape[1]
    for where, rows in (("", slice(None)), ("settings/tau0=0.03", slice(0, 2)), ("settings/tau0=0.1", slice(2, 4))):
        s = read_scalars(path / where)
        assert sorted(s["return/mean"]) == list(range(1, E + 1)), where  # one step per episode, 1-based
        for e in range(1, E + 1):
            col = r[rows, e - 1]
            np.testing.assert_allclose([s["return/mean"][e], s["return/min"][e], s["return/max"][e]],
                                       [col.mean(), col.min(), col.max()], rtol=1e-5, atol=1e-6)
            assert s["length/mean"][e] == pytest.approx(ln[rows, e - 1].mean(), rel=1e-6)
            for name, code in (("success", OUTCOME_SUCCESS), ("failure", OUTCOME_FAILURE),
                               ("timeout", OUTCOME_TIMEOUT)):
                assert s[f"outcome/{name}"][e] == pytest.approx((oc[rows, e - 1] == code).mean()), (where, name, e)
        for step, tau in s["temperature/mean"].items():  # τ decays from the setting's τ0 (eq. 18)
            assert s["temperature/min"][step] <= tau <= s["temperature/max"][step]
        if where:
            tau0 = float(where.split("=")[1])
            assert all(0 < t <= tau0 * (1 + 1e-6) for t in s["temperature/max"].values())
            assert min(s["temperature/min"].values()) < tau0  # it did decay
    main = read_scalars(path)
    steps = json.loads((path / "summary.json").read_text())["env_steps"]
    assert len(main["speed/control_steps_per_s"]) >= 1 and all(v > 0 for v in main["speed/control_steps_per_s"].values())
    assert steps > 0


@pytest.mark.slow
def test_plain_progress_lines_when_stderr_is_not_a_terminal(logged):
    path, err, out = logged
    assert "\r" not in err
    lines = err.splitlines()
    legend = [line for line in lines if "ret = mean return of the last finished episode per learner" in line]
    ticks = [line for line in lines if re.match(r"wfdcob/nav: ep \d+/20 \(\d+%\), \d+ s, steps_s \S+, ret \S+$", line)]
    assert len(legend) == 1 and lines.index(legend[0]) < lines.index(ticks[0])
    chunks = json.loads((path / "summary.json").read_text())["chunks"]
    assert len(ticks) == chunks  # log.progress_every_s=0: one line per chunk
    assert ticks[-1].startswith("wfdcob/nav: ep 20/20 (100%)")
    # the sweep's table: one line per setting, then the legend
    table = [line for line in out.splitlines() if re.match(r"^ [*= ?] +\d +tau0=", line)]
    assert sorted(line.split()[2] for line in table) == sorted(f"tau0={v:g}" for v in VALUES)
    assert table[0].split()[:2] == ["*", "1"] and "Welch" in out


class _Stream(io.StringIO):
    def isatty(self):
        return False


def test_plain_progress_every_n_seconds():
    """Fake clock: chunks at t = 0, 4, 8, 12, 16, 30 s; with plain_every_s=10 lines come at 12 and 30 s
    (10 s after the last line, which the start counts as) and one at the end for what followed."""
    now = [0.0]
    stats = iter([(0, 0, 0.0), (1, 100, -1.0), (2, 200, -0.5), (3, 300, 0.0), (4, 400, 0.5), (5, 500, 1.0),
                  (6, 600, 1.5)])
    stream = _Stream()
    p = hostloop.Progress(6, "m/t", lambda c: next(stats), None, plain_every_s=10, stream=stream,
                          clock=lambda: now[0])
    state = hostloop.LoopState(None)
    state.t0 = __import__("time").perf_counter()
    for t in (4, 8, 12, 16, 30, 31):
        now[0] = t
        p.after_chunk(state)
    now[0] = 33
    p.close()
    lines = stream.getvalue().splitlines()
    assert "ret = mean return" in lines[0]
    assert [line.split(",")[0] for line in lines[1:]] == ["m/t: ep 3/6 (50%)", "m/t: ep 5/6 (83%)", "m/t: ep 6/6 (100%)"]
    assert [line.split(", ")[1] for line in lines[1:]] == ["12 s", "30 s", "33 s"]


def test_tensorboard_without_tensorboardx_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    for name in ["tensorboardX", "tensorboardX.proto", "tensorboardX.record_writer",
                 *[m for m in sys.modules if m.startswith("tensorboardX.")]]:
        monkeypatch.setitem(sys.modules, name, None)  # importing it fails
    assert train_main(["log.tensorboard=true", "progress=false", f"out={tmp_path}", "name=r"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: log.tensorboard=true needs tensorboardX: pip install 'wfjax[tensorboard]' " \
                  "(or pip install tensorboardX)"
    assert not (tmp_path / "r").exists()


def test_unknown_log_key_is_a_one_line_error(tmp_path, capsys):
    assert train_main(["+log.every=3", "progress=false", f"out={tmp_path}", "name=r"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown option 'log.every'") and "progress_every_s" in err and "\n" not in err
