"""Per-term episode sums in training's records (issue 35 item 4): every finished episode's sum of
each reward term reaches ``Records.terms``, terms.csv, summary.json and the library's Result; the
terms of an episode add up to its return; the maze has none; checkpoints written before the records
kept them restore with NaN terms, and a resume from a new one continues them bit-identically."""

import json
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from wfjax.cli.run import Run
from wfjax.cli.train import compose
from wfjax.core import basis, ngnet
from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from wfjax.io import checkpoint as ck

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small_bf(tmp_path_factory):
    net = basis.space_filling(6, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=5)
    path = tmp_path_factory.mktemp("bf") / "bf6.dat"
    ngnet.save_dat(net, path)
    return path


def _read_terms(path: Path) -> tuple[list[str], np.ndarray]:
    """terms.csv's header and rows (learner, episode, terms...), read independently of the writer."""
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


def _check_sums(terms: np.ndarray, returns: np.ndarray) -> None:
    """Each episode's terms add up to its return, to float32 rounding of the two summation orders."""
    assert np.all(np.isfinite(terms)) and terms.shape[:-1] == returns.shape
    scale = np.abs(terms).sum(-1) + np.abs(returns)
    assert np.all(np.abs(terms.astype(np.float64).sum(-1) - returns) <= 1e-5 * scale + 1e-6), (terms, returns)


@pytest.mark.slow
@pytest.mark.parametrize("task,names", [("crawl", ["velocity", "fall"]), ("jump", ["height", "head", "limb"])])
def test_humanoid_records_terms_that_add_up_to_the_return(tmp_path, small_bf, task, names):
    """Three short episodes of two learners: ``Records.terms`` (in ``reward_terms`` order) adds up to
    each episode's return, terms.csv holds the same numbers, summary.json the per-term means of the
    first and final windows (recomputed here from the CSV), which add up to the final mean return."""
    cfg = compose([f"task={task}", "method=dcob", "seeds=2", "episodes=3", "chunk=40", f"bf={small_bf}",
                   "task.env.max_time=0.2", f"out={tmp_path}", "name=r", "progress=false",
                   "checkpoint.enabled=false"])
    run = Run(cfg, tmp_path / "r")
    s = run.train(progress=False)
    rec = run.carry.records
    returns, terms = np.asarray(rec.returns)[:2], np.asarray(rec.terms)[:2]
    assert terms.shape == (2, 3, len(names)) and terms.dtype == np.float32
    assert list(run.env.reward_terms) == names
    _check_sums(terms, returns)
    header, rows = _read_terms(tmp_path / "r" / "terms.csv")
    assert header == ["learner", "episode", *names]
    assert rows.shape == (6, 2 + len(names))
    assert np.array_equal(rows[:, 0], [0, 0, 0, 1, 1, 1]) and np.array_equal(rows[:, 1], [1, 2, 3, 1, 2, 3])
    assert np.allclose(rows[:, 2:], terms.reshape(6, -1), rtol=1e-5, atol=1e-7)  # printed with %.6g
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary == json.loads(json.dumps(s, default=float))
    assert summary["reward_terms"] == names and summary["episodes_without_terms"] == 0
    w = summary["final_window"]
    assert w == 1
    for k, n in enumerate(names):
        assert summary["final_mean_terms"][n] == pytest.approx(terms[:, -w:, k].mean(), rel=1e-6, abs=1e-7)
        assert summary["first_mean_terms"][n] == pytest.approx(terms[:, :w, k].mean(), rel=1e-6, abs=1e-7)
    assert sum(summary["final_mean_terms"].values()) == pytest.approx(summary["final_mean_return"], rel=1e-4,
                                                                      abs=1e-5)


def test_maze_has_no_terms_and_no_terms_file(tmp_path):
    """The maze names no reward terms: its records hold (E, 0) terms, its run folder has no
    terms.csv, its summary no term keys, its checkpoint no ``1/terms``; the library's Result holds
    (episodes, learners, 0) terms."""
    import wfjax

    r = wfjax.train("task=nav", "seeds=2", "episodes=4", "name=m", out=tmp_path, progress=False)
    assert r.term_names == () and r.terms.shape == (4, 2, 0) and r.carry.records.terms.shape[1:] == (4, 0)
    assert not (tmp_path / "m" / "terms.csv").exists()
    assert not {"reward_terms", "final_mean_terms", "first_mean_terms", "episodes_without_terms"} & set(r.summary)
    ckpts = ck.Checkpoints(tmp_path / "m", keep=None, create=False)
    saved = ckpts.saved_leaves(ckpts.latest())
    assert "1/returns" in saved and not any(k.startswith("1/terms") for k in saved)


def _pendulum(tmp_path, *args, **kw):
    import wfjax

    return wfjax.train("task=examples.pendulum:Pendulum", "method=dcob", "seeds=2", *args, out=tmp_path,
                       progress=False, **kw)


def _resume(run_dir, *args):
    import wfjax

    return wfjax.train(f"resume={run_dir}", *args, progress=False)


@pytest.mark.slow
def test_pendulum_result_terms_add_up_and_resume_continues_them(tmp_path, monkeypatch):
    """The example task (outside the package): the library's Result has (episodes, learners, 2)
    terms adding up to the returns; a run stopped at a checkpoint and resumed to more episodes
    holds terms bit-identical to one trained straight through."""
    monkeypatch.chdir(REPO)
    monkeypatch.syspath_prepend(str(REPO))
    full = _pendulum(tmp_path, "episodes=6", "name=full")
    assert full.term_names == ("height", "effort") and full.terms.shape == (6, 2, 2)
    _check_sums(full.terms, full.returns)
    assert full.summary["reward_terms"] == ["height", "effort"]
    part = _pendulum(tmp_path, "episodes=3", "name=part")
    assert np.array_equal(part.terms, full.terms[:3])
    resumed = _resume(tmp_path / "part", "episodes=6")
    assert np.array_equal(resumed.returns, full.returns) and np.array_equal(resumed.terms, full.terms)
    assert (tmp_path / "part" / "terms.csv").read_text() == (tmp_path / "full" / "terms.csv").read_text()


def test_checkpoint_without_terms_restores_them_as_nan(tmp_path, monkeypatch):
    """A checkpoint in the records layout before ``1/terms`` ("plain") is recognised by its leaves
    and restores with NaN terms (every other leaf as saved); the summary then leaves those episodes
    out of the term means and counts them."""
    monkeypatch.chdir(REPO)
    monkeypatch.syspath_prepend(str(REPO))
    r = _pendulum(tmp_path, "episodes=3", "name=old")
    run = Run.from_dir(tmp_path / "old")
    carry = run.repad(r.carry)
    ckpts = ck.Checkpoints(tmp_path / "plain", keep=None)
    new_named = ck.to_named
    monkeypatch.setattr(ck, "to_named", lambda t, env=ck.ENV_LAYOUTS[0], records="plain": new_named(t, env, records))
    ckpts.save(1, carry, {"format": ck.FORMAT})
    monkeypatch.setattr(ck, "to_named", new_named)
    saved = ckpts.saved_leaves(1)
    assert "1/returns" in saved and "1/terms" not in saved
    assert ck.saved_layout(saved, run.abstract_carry())[0] == ("terms", "plain")
    got, _, _ = ckpts.restore(run.abstract_carry(), 1)
    assert np.all(np.isnan(np.asarray(got.records.terms)))
    for a, b in zip(jax.tree.leaves(got.learners), jax.tree.leaves(carry.learners)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    for name in ("returns", "lengths", "outcomes"):
        assert np.array_equal(np.asarray(getattr(got.records, name)), np.asarray(getattr(carry.records, name)))
    summary = run.write_logs(got.records, {})
    assert summary["episodes_without_terms"] == 6 and summary["final_mean_terms"] == {"height": None, "effort": None}


def test_term_summary_leaves_out_episodes_without_terms():
    """metrics.term_summary against hand-computed means: NaN episodes are left out and counted."""
    from wfjax.io.metrics import term_summary

    t = np.array([[[1.0, -1.0], [2.0, 0.0], [np.nan, np.nan]],
                  [[3.0, -3.0], [4.0, -2.0], [5.0, 1.0]]], np.float32)
    s = term_summary(t, ("a", "b"), 1)
    assert s == {"reward_terms": ["a", "b"], "first_mean_terms": {"a": 2.0, "b": -2.0},
                 "final_mean_terms": {"a": 5.0, "b": 1.0}, "episodes_without_terms": 1}
    assert term_summary(t, ("a", "b"), 2)["first_mean_terms"] == {"a": 2.5, "b": -1.5}


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
