"""The library face (issue 35): ``wfjax.train(...)`` trains what the training command trains with the
same overrides and returns its CSVs' cells, summary and learner table as arrays and dicts; with
``out=None`` nothing at all is written; the layers beneath it (``wfjax.spec`` → a
:class:`wfjax.train.batch.Batch` → a :class:`wfjax.cli.run.Run`) need no run folder or command."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import wfjax
from wfjax.cli.config import ConfigError
from wfjax.cli.run import NonFiniteError
from wfjax.cli.train import train_main
from wfjax.train.batch import Batch

REPO = Path(__file__).resolve().parents[1]
NAV = ["task=nav", "method=dcob", "seeds=2", "episodes=20", "chunk=50", "progress=false"]
# summary.json's keys that measure this process (times, rates, the machine), not the training
MEASURED = {"compile_s", "train_wall_s", "total_wall_s", "env_steps_per_s", "machine"}


def cells(path: Path) -> list[list[str]]:
    """The cells of a run folder's episode × learner table, without its episode column."""
    with open(path) as f:
        return [row[1:] for row in list(csv.reader(f))[1:]]


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """(the library's result with out=None, the run folder the command writes for the same overrides)."""
    out = tmp_path_factory.mktemp("cli")
    assert train_main(NAV + [f"out={out}", "name=r", "checkpoint.enabled=false"]) == 0
    return wfjax.train(*NAV), out / "r"


def test_results_equal_the_commands_csv_files(both):
    r, d = both
    assert r.run_dir is None
    assert r.returns.shape == r.lengths.shape == r.outcomes.shape == (20, 2)
    assert r.returns.dtype == np.float32 and r.lengths.dtype.kind == r.outcomes.dtype.kind == "i"
    assert [["%.6g" % v for v in row] for row in r.returns] == cells(d / "returns.csv")
    assert [[str(v) for v in row] for row in r.lengths] == cells(d / "lengths.csv")
    assert [[str(v) for v in row] for row in r.outcomes] == cells(d / "outcomes.csv")
    # the last return of every learner is the one in its final carry (another path to the same number)
    L, rec = r.carry
    assert np.array_equal(np.asarray(rec.returns)[:2, 19], r.returns[19])
    assert set(np.unique(r.outcomes)) <= {1, 2, 3, 4}


@pytest.mark.slow
def test_summary_and_learner_table_are_the_commands(both):
    r, d = both
    stored = json.loads((d / "summary.json").read_text())
    got = json.loads(json.dumps(r.summary, default=float))
    assert set(got) == set(stored)
    assert {k: v for k, v in got.items() if k not in MEASURED} == {k: v for k, v in stored.items() if k not in MEASURED}
    with open(d / "learners.csv") as f:
        rows = list(csv.DictReader(f))
    assert [{k: f"{v:g}" if isinstance(v, float) else str(v) for k, v in row.items()} for row in r.learners] == rows
    import yaml

    assert r.config == yaml.safe_load((d / "config.yaml").read_text())
    assert jax.tree.leaves(r.params)[0].shape[0] == 2


def test_keyword_overrides_are_the_same_overrides(both):
    r, _ = both
    again = wfjax.train(task="nav", method="dcob", seeds=2, episodes=20, chunk=50, progress=False)
    assert np.array_equal(again.returns, r.returns) and np.array_equal(again.outcomes, r.outcomes)


def test_a_batch_runs_to_the_same_results_without_a_run_or_folder(both):
    r, _ = both
    batch = wfjax.batch(*NAV)
    assert isinstance(batch, Batch) and not hasattr(batch, "dir")
    assert batch.n == 2 and batch.learner_table() == r.learners
    state = batch.run()
    assert np.array_equal(np.asarray(state.carry[1].returns)[: batch.n].T, r.returns)


@pytest.mark.slow
def test_a_sweeps_learner_table(tmp_path):
    r = wfjax.train("task=nav", "method=dcob", "seeds=2", "episodes=3", "chunk=50", "progress=false",
                    "sweep.tau0=[0.1,5.0]")
    assert r.returns.shape == (3, 4)
    assert [(x["learner"], x["setting"], x["seed_index"], x["tau0"]) for x in r.learners] == \
        [(0, 0, 0, 0.1), (1, 0, 1, 0.1), (2, 1, 0, 5.0), (3, 1, 1, 5.0)]


@pytest.mark.slow
def test_out_writes_the_commands_run_folder(both, tmp_path):
    r, d = both
    got = wfjax.train(*NAV, "name=lib", out=tmp_path)  # checkpoints (and checkpoint.json, their keep) as the command saves them
    assert got.run_dir == tmp_path / "lib"
    assert sorted(p.name for p in got.run_dir.iterdir()) == sorted([p.name for p in d.iterdir()] + ["checkpoints", "checkpoint.json"])
    for name in ("returns.csv", "lengths.csv", "outcomes.csv", "learners.csv", "config.yaml"):
        assert (got.run_dir / name).read_text() == (d / name).read_text(), name
    assert np.array_equal(got.returns, r.returns)
    ev = wfjax.evaluate(got.run_dir, episodes=2, max_steps=20, write=False)
    assert ev["learners"] == 2 and ev["step"] == got.summary["chunks"]
    assert len(ev["policies"]["greedy"]["per_learner"]) == 2
    assert sorted(p.name for p in got.run_dir.iterdir()) == sorted([p.name for p in d.iterdir()] + ["checkpoints", "checkpoint.json"])


def test_bad_input_is_a_one_line_error():
    with pytest.raises(ConfigError, match="unknown task 'navv'"):
        wfjax.train("task=navv")
    with pytest.raises(ValueError, match="keyword out="):
        wfjax.train("out=somewhere")
    with pytest.raises(TypeError, match="key=value"):
        wfjax.train(3)


@pytest.mark.slow
def test_out_none_writes_nothing(tmp_path):
    """A fresh process with its working folder, home, cache and temporary folders in ``tmp_path``:
    after ``wfjax.train(...)`` only JAX's persistent compilation cache holds files."""
    for sub in ("cwd", "home", "cache", "tmp"):
        (tmp_path / sub).mkdir()
    env = dict(os.environ, HOME=str(tmp_path / "home"), XDG_CACHE_HOME=str(tmp_path / "cache"),
               TMPDIR=str(tmp_path / "tmp"), PYTHONPATH=str(REPO), MPLCONFIGDIR=str(tmp_path / "home" / "mpl"))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    code = ("import wfjax; r = wfjax.train('task=nav', 'method=dcob', 'seeds=2', 'episodes=20'); "
            "print(r.returns.shape, r.run_dir)")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path / "cwd", env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split("\n")[-2] == "(20, 2) None", p.stdout
    written = sorted(str(f.relative_to(tmp_path)) for f in tmp_path.rglob("*") if f.is_file())
    assert all(f.startswith(os.path.join("cache", "wfjax", "xla") + os.sep) for f in written), written


def test_import_wfjax_starts_no_jax():
    p = subprocess.run([sys.executable, "-c", "import sys, wfjax; print('jax' in sys.modules, callable(wfjax.train))"],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.stdout.split() == ["False", "True"], p.stderr


NONFINITE = ["method=wf", "seeds=1", "episodes=30", "chunk=20", "sweep.alpha0=[0.7,1e6]", "progress=false"]


@pytest.mark.slow
def test_ragged_logs_are_the_csvs_cells_with_nan_and_zero_where_they_are_empty(tmp_path):
    """A learner dropped after a non-finite update has fewer episodes: the cells the CSVs leave
    empty are NaN (returns) and 0 (lengths, outcomes); a stop raises with the result so far."""
    assert train_main(NONFINITE + ["on_nonfinite=drop", f"out={tmp_path}", "name=r"]) == 0
    r = wfjax.train(*NONFINITE, "on_nonfinite=drop")
    for name, got in (("returns", r.returns), ("lengths", r.lengths), ("outcomes", r.outcomes)):
        table = cells(tmp_path / "r" / f"{name}.csv")
        assert got.shape == (len(table), 2), name
        want = [[c if c else ("nan" if name == "returns" else "0") for c in row] for row in table]
        fmt = "%.6g" if name == "returns" else "%d"
        assert [[fmt % v for v in row] for row in got] == want, name
    assert np.isnan(r.returns[:, 1]).any() and not np.isnan(r.returns[:, 0]).any()
    assert r.summary["diverged_learners"][0]["learner"] == 1
    with pytest.raises(NonFiniteError, match="has no folder") as e:
        wfjax.train(*NONFINITE, "on_nonfinite=stop")
    assert e.value.result.summary["diverged_learners"] == r.summary["diverged_learners"]
