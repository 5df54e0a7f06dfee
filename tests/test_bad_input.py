"""Bad input (issue 14, cases in docs/bad_input.md): run folders that cannot be clobbered (existing
folders refused unless overwrite=true, one run per folder at a time, names that stay inside out=,
leftover orbax tmp folders cleaned), non-finite learners that keep their logs or are dropped, carry
memory checked before allocating, and one-line errors (exit 2) instead of tracebacks."""

from __future__ import annotations

import ctypes.util
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest
import yaml

from wfjax.io import checkpoint as ck
from wfjax.io import render
from wfjax.cli.train import compose, train_main
from wfjax.io.reporting import read_table
from wfjax.cli.config import build
from wfjax.cli.run import NonFiniteError, Run
from wfjax.train.batch import Batch
from wfjax.io.rundir import RunFolderError, RunLock
from _shared import TINY, one_line, shared_once, train  # noqa: E402


REPO = Path(__file__).resolve().parents[1]


def script(name: str, *args, env_extra=None, timeout=300):
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(REPO), **(env_extra or {}))
    return subprocess.run([sys.executable, str(REPO / "scripts" / name), *args], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=timeout)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A finished 2-learner navigation run (read-only use)."""
    root = shared_once(tmp_path_factory, "bad-input-run", lambda p: train(p, "name=r"))
    return root / "r"


@pytest.fixture
def unwritable(tmp_path):
    """A path below a regular file: no folder can be made there, even as root."""
    f = tmp_path / "a-file"
    f.write_text("")
    return f / "sub"


# -- 1. an existing run folder is refused unless overwrite=true ----------------------------------
@pytest.mark.slow
def test_existing_run_folder_is_refused_unless_overwrite(tmp_path, capsys):
    assert train(tmp_path, "name=r") == 0
    before = (tmp_path / "r" / "returns.csv").read_text()
    (tmp_path / "r" / "evaluation.json").write_text("{}")  # an evaluation of the first run
    capsys.readouterr()
    assert train(tmp_path, "name=r", "seed=7") == 2
    err = one_line(capsys.readouterr().err)
    assert "already exists" in err and f"resume={tmp_path / 'r'}" in err and "overwrite=true" in err, err
    assert (tmp_path / "r" / "returns.csv").read_text() == before
    assert train(tmp_path, "name=r", "seed=7", "overwrite=true") == 0  # same program: served by the cache
    assert "cleared" in capsys.readouterr().err
    assert not (tmp_path / "r" / "evaluation.json").exists()  # nothing of the first run is left
    cfg = yaml.safe_load((tmp_path / "r" / "config.yaml").read_text())
    assert cfg["seed"] == 7
    assert (tmp_path / "r" / "returns.csv").read_text() != before  # another master seed, other returns
    run = Run.from_dir(tmp_path / "r")
    for step in run.checkpoints(create=False).steps():  # every checkpoint is the new run's
        assert run.restore(step)[1]["config"]["seed"] == 7


@pytest.mark.slow
def test_empty_existing_folder_is_used(tmp_path):
    (tmp_path / "r").mkdir()
    assert train(tmp_path, "name=r") == 0


# -- 2. one run per folder at a time --------------------------------------------------------------
def test_locked_run_folder_names_the_holder(tmp_path, capsys):
    held = RunLock(tmp_path / "r").acquire()
    try:
        assert train(tmp_path, "name=r") == 2
        err = one_line(capsys.readouterr().err)
        assert "in use by another run" in err and f"pid {os.getpid()}" in err, err
    finally:
        held.release()
    assert train(tmp_path, "name=r") == 0  # a leftover lock file alone does not make a folder taken
    held = RunLock(tmp_path / "r").acquire()
    try:
        assert train_main([f"resume={tmp_path / 'r'}", "progress=false"]) == 2
        assert f"pid {os.getpid()}" in one_line(capsys.readouterr().err)
    finally:
        held.release()


def test_training_holds_the_lock(tmp_path):
    run = Run(compose(TINY + [f"out={tmp_path}", "name=r"]), tmp_path / "r")
    seen = []

    def hook(carry, chunks):
        with pytest.raises(RunFolderError, match=f"pid {os.getpid()}"):
            RunLock(run.dir).acquire()
        seen.append(chunks)

    run.train(progress=False, on_chunk=hook)
    assert seen
    RunLock(run.dir).acquire().release()  # released at the end


# -- 4. a name is one path component --------------------------------------------------------------
@pytest.mark.parametrize("name", ["", "../y", "a/b", "..", "."])
def test_bad_names_are_rejected(tmp_path, capsys, name):
    out = tmp_path / "out"
    assert train(out, f"name={name}") == 2
    err = one_line(capsys.readouterr().err)
    assert "name=" in err
    assert not out.exists() and not (tmp_path / "y").exists()


# -- 5. non-finite updates: ragged logs (stop) or the learner dropped (drop) ----------------------
NONFINITE = ["method=wf", "seeds=1", "episodes=30", "chunk=20", "sweep.alpha0=[0.7,1e6]", "progress=false"]


def _nonfinite(tmp, mode):
    run = Run(compose(NONFINITE + [f"out={tmp}", "name=r"]), tmp / "r")
    err = None
    try:
        run.train(progress=False, on_nonfinite=mode, checkpoint={"every_episodes": 0, "every_chunks": 0, "keep": 1})
    except NonFiniteError as e:
        err = str(e)
    (tmp / "error.json").write_text(json.dumps(err))


@pytest.fixture(scope="module", params=["stop", "drop"])
def nonfinite(request, tmp_path_factory):
    root = shared_once(tmp_path_factory, f"bad-input-nonfinite-{request.param}",
                       lambda p: _nonfinite(p, request.param))
    return request.param, root / "r", json.loads((root / "error.json").read_text())


def _cells(path: Path) -> list[int]:
    """Non-empty cells per learner column of a run table."""
    rows = [line.split(",")[1:] for line in path.read_text().strip().splitlines()[1:]]
    return [sum(1 for r in rows if r[s] != "") for s in range(len(rows[0]))]


@pytest.mark.slow
def test_nonfinite_keeps_every_learners_episodes(nonfinite):
    mode, d, err = nonfinite
    summary = json.loads((d / "summary.json").read_text())
    [div] = summary["diverged_learners"]
    assert div["learner"] == 1 and div["setting"] == 1
    done = summary["episodes_completed_per_learner"]
    assert done[1] == div["episode"] - 1 and done[0] > done[1]  # the healthy learner is not cut
    assert _cells(d / "returns.csv") == done and _cells(d / "lengths.csv") == done
    assert _cells(d / "outcomes.csv") == [done[0], done[1] + 1]
    outcomes = read_table(d / "outcomes.csv")
    assert outcomes[1, done[1]] == 5 and summary["outcome_codes"]["5"] == "diverged"
    r = read_table(d / "returns.csv")
    assert np.isnan(r[1, done[1]:]).all() and np.isfinite(r[0, :done[0]]).all()
    assert summary["learners"] == 1 and summary["episodes"] == done[0] and summary["on_nonfinite"] == mode
    assert "every seed diverged" in (d / "sweep.md").read_text()
    if mode == "stop":
        assert err and "\n" not in err and "learner 1" in err and "on_nonfinite=drop" in err
        assert Run.from_dir(d).restore()[1]["reason"] == "nonfinite"
    else:
        assert err is None and done[0] == 30  # dropped: the other learner trained to the end
        assert Run.from_dir(d).restore()[1]["reason"] == "final"


@pytest.mark.slow
def test_drop_is_a_cli_option(tmp_path, capsys):
    assert train_main(NONFINITE + ["episodes=8", "on_nonfinite=drop", f"out={tmp_path}", "name=r"]) == 0
    err = capsys.readouterr().err
    assert "dropped" in err and "learner 1" in err
    assert train_main(NONFINITE + ["on_nonfinite=skip", f"out={tmp_path}", "name=s"]) == 2
    assert "stop or drop" in one_line(capsys.readouterr().err)


# -- 6. tmp folders of killed saves are cleaned at the next start -----------------------------------
def test_orbax_tmp_folders_are_cleaned(tmp_path, tiny_run, capsys):
    import shutil

    d = tmp_path / "r"
    shutil.copytree(tiny_run, d)
    tmp = d / "checkpoints" / "99.orbax-checkpoint-tmp-1234"
    tmp.mkdir()
    (tmp / "junk").write_text("x")
    assert train_main([f"resume={d}", "progress=false"]) == 0
    assert not tmp.exists() and "unfinished checkpoint save" in capsys.readouterr().err


# -- 7. basis files that are not Gaussians ----------------------------------------------------------
def test_bad_basis_file_is_a_one_line_error(tmp_path, capsys):
    dat = tmp_path / "neg.dat"
    dat.write_text(textwrap.dedent("""\
        TGaussianUnit 0
          mu
            dim1 2
            val 0 0.1
            val 1 0.2
          end
          invSigma
            rows 2
            cols 2
            row 0 -100 0
            row 1 0 -100
          end
        end
    """))
    assert train(tmp_path / "runs", f"bf={dat}", "name=x") == 2
    err = one_line(capsys.readouterr().err)
    assert f"{dat}:1:" in err and "unit 0" in err and "not positive definite" in err, err
    assert not (tmp_path / "runs").exists()


# -- 8. time_limit_s and the carry's memory ---------------------------------------------------------
@pytest.mark.parametrize("value, words", [("-5", "> 0"), ("0", "> 0"), ("nan", "> 0"), ("abc", "a number")])
def test_time_limit_must_be_positive(tmp_path, capsys, value, words):
    assert train(tmp_path, f"time_limit_s={value}", "name=x") == 2
    assert words in one_line(capsys.readouterr().err)
    assert not tmp_path.joinpath("x").exists()


def test_carry_that_cannot_fit_is_refused_before_allocating(tmp_path, capsys):
    assert train(tmp_path, "seeds=100000000", "name=x") == 2
    err = one_line(capsys.readouterr().err)
    assert "do not fit" in err and "GiB" in err and "bytes per learner" in err, err
    assert not (tmp_path / "x").exists()


def test_memory_check_uses_the_free_memory(tmp_path, capsys, monkeypatch):
    import wfjax.train.batch as run_mod

    monkeypatch.setattr(run_mod, "available_memory", lambda mesh: (10_000, "test memory"))
    assert train(tmp_path, "name=x") == 2
    err = one_line(capsys.readouterr().err)
    assert "do not fit" in err and "test memory" in err, err


def test_carry_estimate_equals_the_allocated_carry():
    run = Batch(build(compose(["seeds=3", "episodes=7"])))
    real = sum(x.nbytes for x in jax.tree.leaves(run.init()))
    assert run.carry_bytes() == real == 3 * run.carry_bytes(1)
    spec = importlib.util.spec_from_file_location("carry_memory", REPO / "benchmarks" / "carry_memory.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.carry_bytes(["task=nav", "method=wfdcob"], 2)["bytes_per_learner"] == \
        Batch(build(compose(["episodes=1000"]))).carry_bytes(1)


# -- 10. one-line errors (exit 2) -------------------------------------------------------------------
def test_unwritable_out_is_a_one_line_error(unwritable, capsys):
    assert train(unwritable, "checkpoint.enabled=false", "name=x") == 2
    assert "cannot write the run folder" in one_line(capsys.readouterr().err)
    assert train(unwritable, "name=x") == 2
    one_line(capsys.readouterr().err)


def test_plot_to_unwritable_out(tiny_run, unwritable):
    p = script("plot.py", "--out", str(unwritable / "p.png"), str(tiny_run))
    assert p.returncode == 2 and one_line(p.stderr)


@pytest.mark.parametrize("args, words", [(["--zoom-from", "2"], "--zoom-from must be a fraction below 1"),
                                         (["--zoom-from", "nan"], "--zoom-from"),
                                         (["--smooth", "0"], "--smooth must be >= 1")])
def test_plot_options_out_of_range(tiny_run, tmp_path, args, words):
    p = script("plot.py", "--out", str(tmp_path / "p.png"), *args, str(tiny_run))
    assert p.returncode == 2 and words in one_line(p.stderr), p.stderr  # --zoom-from 2 was an IndexError
    assert not (tmp_path / "p.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("args, word", [
    (["grid", "--units", "0"], "--units"), (["grid", "--units", "1"], "--units"), (["em", "--units", "0"], "--units"),
    (["bubble", "--units", "3", "--seed", "-1"], "--seed must be 0 to 4294967295"),
    (["grid", "--units", "4", "--out", "UNWRITABLE/g.dat"], "UNWRITABLE")])
def test_make_basis_errors(unwritable, args, word):
    p = script("make_basis.py", *[a.replace("UNWRITABLE", str(unwritable)) for a in args])
    assert p.returncode == 2, p.stderr[-2000:]
    err = one_line(p.stderr)
    assert word.replace("UNWRITABLE", str(unwritable.parent)) in err, err


@pytest.mark.parametrize("value", ["0", "abc", "-1"])
def test_cpu_devices_exit_code(value):
    p = script("train.py", f"cpu_devices={value}")
    assert p.returncode == 2 and "cpu_devices" in one_line(p.stderr)


def test_invalid_mujoco_gl(tiny_run, tmp_path):
    for name, args in (("evaluate.py", [f"run={tiny_run}", "episodes=1"]),
                       ("evaluate.py", [f"run={tiny_run}", "video=0"]),
                       ("train.py", ["task=crawl", f"out={tmp_path}"])):
        p = script(name, *args, env_extra={"MUJOCO_GL": "bogus"})
        assert p.returncode == 2 and "MUJOCO_GL='bogus'" in one_line(p.stderr), (name, p.stderr[-2000:])
    assert not list(tmp_path.iterdir())


class _BrokenContext:
    """A GL context whose library is missing (as mujoco.osmesa without libOSMesa): __init__ fails
    before setting its fields, and free / __del__ then raise AttributeError."""

    def __init__(self, w, h):
        raise RuntimeError("Attempt to call an undefined function OSMesaCreateContextExt")

    def free(self):
        if self._context:
            pass

    def __del__(self):
        self.free()


def test_gl_backend_without_its_library_is_one_line(capsys):
    import gc

    with pytest.raises(render.RenderError, match="cannot create a context.*libosmesa6") as e:
        render._probe(_BrokenContext, "osmesa")
    assert "\n" not in str(e.value)
    gc.collect()
    assert "Exception ignored" not in capsys.readouterr().err


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="libOSMesa is installed here")
def test_osmesa_missing_for_real():
    code = "from wfjax.io import render\ntry:\n    render.gl_backend('osmesa')\nexcept render.RenderError as e:\n" \
           "    print('error:', e)\n"
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=dict(env, MUJOCO_GL="osmesa", PYTHONPATH=str(REPO)))
    assert "cannot create a context" in p.stdout and "libosmesa6" in p.stdout, p.stdout
    assert "Exception ignored" not in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_evaluate_half_written_run_folders(tiny_run, tmp_path):
    import shutil

    killed = tmp_path / "killed"  # what a kill -9 during compilation leaves
    killed.mkdir()
    for f in ("config.yaml", "bf.dat", "learners.csv", ".lock"):
        shutil.copy(tiny_run / f, killed / f)
    (killed / "checkpoints").mkdir()
    partial = tmp_path / "partial"  # a step folder without orbax's metadata
    shutil.copytree(tiny_run, partial)
    for step in (partial / "checkpoints").iterdir():
        shutil.rmtree(step)
        step.mkdir()
    for d in (killed, partial, tmp_path / "missing"):
        p = script("evaluate.py", f"run={d}", "episodes=1")
        assert p.returncode == 2, p.stderr[-2000:]
        one_line(p.stderr)


def test_ctrl_c_during_compilation_says_there_is_nothing_to_resume(tmp_path, capsys, monkeypatch):
    def interrupted(self, carry):
        raise KeyboardInterrupt

    monkeypatch.setattr(Run, "compile", interrupted)
    assert train(tmp_path, "name=r") == 130
    err = capsys.readouterr().err
    assert "nothing to resume" in err and "resume=" not in err, err
    assert train(tmp_path, "name=r") == 2  # the folder is taken: the hint is honest
    capsys.readouterr()
    assert train(tmp_path, "name=r", "overwrite=true") == 130


def test_ctrl_c_after_a_checkpoint_suggests_resume(tmp_path, capsys, monkeypatch):
    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(Run, "nav_figure", interrupted)  # after the final checkpoint
    assert train(tmp_path, "name=r") == 130
    err = capsys.readouterr().err
    assert f"resume={tmp_path / 'r'}" in err and "latest step" in err, err
