"""Hyper-parameter sweeps (wfjax.io.sweep, ``sweep.*`` overrides): a grid of learner settings × seeds is
one batch, setting-major, and every learner is identical to the same learner of a plain run with that
setting; the per-setting outputs (sweep.json, sweep.md, sweep_best.png, learners.csv); one-line
errors for keys that cannot be swept and invalid values."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from wfjax.io import sweep
from wfjax.cli.train import compose, train_main
from wfjax.cli.config import ConfigError
from wfjax.cli.run import Run
from _shared import shared_once  # noqa: E402


SMALL = ["seeds=2", "episodes=20", "chunk=50"]  # same compiled chunk as tests/test_training.py's reference run
VALUES = (0.03, 0.1)


def build(path: Path, args) -> None:
    run = Run(compose(list(args) + ["progress=false", f"out={path}", "name=run"]), path / "run")
    run.train(progress=False)
    L, rec = run.carry
    np.savez(path / "run" / "records.npz", returns=np.asarray(rec.returns)[: run.n],
             lengths=np.asarray(rec.lengths)[: run.n], outcomes=np.asarray(rec.outcomes)[: run.n])


RUNS = {
    "sweep": SMALL + [f"sweep.tau0=[{VALUES[0]},{VALUES[1]}]"],
    **{f"plain-{v}": SMALL + [f"learner.tau0={v}"] for v in VALUES},
}


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    def get(name):
        path = shared_once(tmp_path_factory, f"wfjax-sweep-{name}", lambda p: build(p, RUNS[name])) / "run"
        return path, dict(np.load(path / "records.npz"))

    return get


# -- the grid --------------------------------------------------------------------------------------
def test_grid_is_row_major_over_the_keys():
    assert sweep.grid({}) == [{}]
    g = sweep.grid({"alpha0": [0.3, 0.5], "tau0": [0.01, 0.02, 0.03]})
    assert len(g) == 6
    assert g[0] == {"alpha0": 0.3, "tau0": 0.01} and g[2] == {"alpha0": 0.3, "tau0": 0.03}
    assert g[3] == {"alpha0": 0.5, "tau0": 0.01} and g[5] == {"alpha0": 0.5, "tau0": 0.03}
    assert sweep.label(g[4]) == "alpha0=0.5 tau0=0.02" and sweep.label({}) == "default"


def test_two_key_sweep_learner_table(tmp_path):
    """settings × seeds learners, setting-major (learner = setting·seeds + seed), built without compiling."""
    cfg = compose(["seeds=3", "sweep.alpha0=[0.3,0.5]", "sweep.tau0=[0.01,0.02]", f"out={tmp_path}", "name=t"])
    run = Run(cfg, tmp_path / "t")
    assert run.n == 12 and run.resolved["sweep"] == {"alpha0": [0.3, 0.5], "tau0": [0.01, 0.02]}
    table = run.learner_table()
    assert [r["learner"] for r in table] == list(range(12))
    assert [r["setting"] for r in table] == [0] * 3 + [1] * 3 + [2] * 3 + [3] * 3
    assert [r["seed_index"] for r in table] == [0, 1, 2] * 4
    assert [(r["alpha0"], r["tau0"]) for r in table[::3]] == [(0.3, 0.01), (0.3, 0.02), (0.5, 0.01), (0.5, 0.02)]
    assert all(r["gamma"] == 0.9 for r in table)  # unswept values stay the run's
    assert not (tmp_path / "t").exists()


# -- the batch equals plain runs ---------------------------------------------------------------------
@pytest.mark.slow
def test_sweep_learners_equal_plain_runs(trained):
    _, sw = trained("sweep")
    assert sw["returns"].shape == (4, 20)
    for i, v in enumerate(VALUES):
        _, plain = trained(f"plain-{v}")
        for k in ("returns", "lengths", "outcomes"):
            np.testing.assert_array_equal(sw[k][2 * i: 2 * i + 2], plain[k], err_msg=f"tau0={v} {k}")
    # the setting matters (else the check above would not tell the settings apart)
    assert not np.array_equal(sw["returns"][:2], sw["returns"][2:])


def test_sweep_outputs(trained):
    path, sw = trained("sweep")
    for f in ("sweep.json", "sweep.md", "sweep_best.png", "learners.csv", "returns.csv", "summary.json"):
        assert (path / f).is_file(), f
    assert (path / "sweep_best.png").read_bytes()[:4] == b"\x89PNG"
    cfg = yaml.safe_load((path / "config.yaml").read_text())
    assert cfg["sweep"] == {"tau0": list(VALUES)} and cfg["seeds"] == 2

    with open(path / "learners.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["learner"]), int(r["setting"]), int(r["seed_index"]), float(r["tau0"])) for r in rows] == \
        [(0, 0, 0, 0.03), (1, 0, 1, 0.03), (2, 1, 0, 0.1), (3, 1, 1, 0.1)]

    data = json.loads((path / "sweep.json").read_text())
    assert data["seeds_per_setting"] == 2
    settings = data["settings"]
    assert [s["setting"] for s in settings] == [{"tau0": v} for v in VALUES]
    assert [s["label"] for s in settings] == ["tau0=0.03", "tau0=0.1"]
    tail = max(1, 20 // 10)
    for i, s in enumerate(settings):
        mine = sw["returns"][2 * i: 2 * i + 2]
        assert s["final_mean_return"] == pytest.approx(mine[:, -tail:].mean(), abs=1e-5)
        assert s["auc_mean_return"] == pytest.approx(mine.mean(), abs=1e-5)
        ever = (sw["outcomes"][2 * i: 2 * i + 2] == 2).any(axis=1).mean()
        assert s["fraction_learners_ever_success"] == pytest.approx(ever)
    # ranks: 1 = best final mean return, consistent with the values
    assert sorted(s["rank"] for s in settings) == [1, 2]
    by_rank = sorted(settings, key=lambda s: s["rank"])
    assert by_rank[0]["final_mean_return"] >= by_rank[1]["final_mean_return"]
    md = (path / "sweep.md").read_text().splitlines()
    table = [line for line in md if line.startswith("| ") and "rank" not in line]
    assert [line.split("|")[2].strip() for line in table] == [s["label"] for s in by_rank]
    assert [int(line.split("|")[1]) for line in table] == [1, 2]
    # the whole-run summary covers every learner
    assert json.loads((path / "summary.json").read_text())["learners"] == 4


# -- errors -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("override, expected", [
    ("sweep.foo=[1,2]", ["sweep.foo", "tau0", "alpha0"]),      # not in the config at all
    ("+sweep.foo=[1,2]", ["unknown option 'sweep.foo'", "tau0"]),  # added with +, but nothing reads it
    ("sweep.gamma=[0.5,1.5]", ["sweep.gamma", "[0, 1)", "1.5"]),
    ("sweep.tau0=[0.1,-1]", ["sweep.tau0", "tau0", "> 0"]),
    ("sweep.alpha0=[]", ["sweep.alpha0", "empty"]),
])
def test_invalid_sweep_is_a_one_line_error(tmp_path, capsys, override, expected):
    assert train_main(["seeds=2", override, f"out={tmp_path}", "name=bad", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    for word in expected:
        assert word in err, (word, err)
    assert not (tmp_path / "bad").exists()


def test_invalid_sweep_raises_config_error():
    with pytest.raises(ConfigError, match=r"sweep\.lam"):
        Run(compose(["sweep.lam=[2.0]"]), None)
    cfg = compose([])  # a config that did not come through the command line (a hand-edited config.yaml)
    cfg["sweep"]["foo"] = [1, 2]
    with pytest.raises(ConfigError, match=r"sweep\.foo is not sweepable; choose from gamma, lam, alpha0"):
        Run(cfg, None)


# -- the per-setting table: intervals over seeds, ties with the best -------------------------------------
def test_ranked_table_marks_settings_not_distinguishable_from_the_best(tmp_path):
    """Three settings × 3 seeds, each learner's final window (last 10 % = episodes 10 of 10) set by
    hand: A = {1.0, 1.2, 1.4} (best), B = {0.9, 1.1, 1.3} (within A's noise: a tie), C = {0.0, 0.01,
    0.02} (far below). Intervals by hand: A's 95 % t interval is 1.2 ± 4.303·0.2/√3."""
    finals = {"A": [1.0, 1.2, 1.4], "B": [0.9, 1.1, 1.3], "C": [0.0, 0.01, 0.02]}
    returns = np.zeros((9, 10))
    returns[:, -1] = [v for k in "BAC" for v in finals[k]]  # settings in the order B, A, C
    written = {}
    rows = sweep.write_outputs(tmp_path, [{"tau0": 0.2}, {"tau0": 0.1}, {"tau0": 0.3}], 3, returns,
                               np.ones((9, 10), int), np.ones((9, 10), int), lambda p, t: written.update({p.name: t}),
                               goal=False)
    by = {r["label"]: r for r in rows}
    a, b, c = by["tau0=0.1"], by["tau0=0.2"], by["tau0=0.3"]
    assert (a["rank"], b["rank"], c["rank"]) == (1, 2, 3)
    assert (a["vs_best"], b["vs_best"], c["vs_best"]) == ("best", "tie", "worse")
    half = 4.303 * 0.2 / np.sqrt(3)
    np.testing.assert_allclose(a["final_return_ci95"], [1.2 - half, 1.2 + half], rtol=1e-4)
    # B − A: −0.1 ± t(4 dof)·√(0.04/3 + 0.04/3) = −0.1 ± 2.776·0.1633
    np.testing.assert_allclose(b["difference_from_best_welch95"], [-0.1, -0.1 - 2.776 * 0.16330, -0.1 + 2.776 * 0.16330],
                               rtol=1e-3)
    assert "fraction_learners_ever_success" not in a  # a task without a goal state: no goal columns
    md = written["sweep.md"]
    assert "seeds ever at goal" not in md and "= (not distinguishable)" in md and "Welch" in md
    lines = sweep.console_table(rows).splitlines()
    assert [line.split()[:3] for line in lines[1:4]] == [["*", "1", "tau0=0.1"], ["=", "2", "tau0=0.2"],
                                                          ["3", "tau0=0.3", "0.0100"]]
    assert any("Welch" in line for line in lines[4:])
    assert (tmp_path / "curve.png").is_file() and (tmp_path / "sweep_best.png").is_file()
