"""Fuzz tests of what lies around the config (issue 37): a damaged run folder (garbled or missing
config.yaml, truncated CSVs, removed or half-written checkpoint steps, foreign steps, a garbled
basis record, symbolic links) given to ``resume=`` and ``scripts/evaluate.py``, and odd
environments (``JAX_PLATFORMS``, unwritable caches, a closed stdout) given to ``scripts/train.py``:
each either works or stops with one ``error:`` line (exit 2), after at most some ``warning:``
lines, and never with a traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wfjax.cli.evaluate import main as evaluate
from wfjax.cli.train import train_main
from _shared import shared_once  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TINY = ["seeds=2", "episodes=5", "chunk=50", "progress=false", "checkpoint.every_chunks=2",
        "checkpoint.every_episodes=0", "checkpoint.min_interval_s=0", "checkpoint.keep=null"]


def works_or_one_line(rc: int, err: str) -> None:
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    if rc == 0:
        return
    assert rc == 2, (rc, err)
    errors = [line for line in lines if line.startswith("error: ")]
    others = [line for line in lines if not line.startswith(("error: ", "warning: "))]
    assert len(errors) == 1 and lines[-1] == errors[0] and not others, err


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    root = shared_once(tmp_path_factory, "folder-fuzz-run", lambda p: train_main(TINY + [f"out={p}", "name=r"]))
    return root / "r"


def _steps(run: Path) -> list[Path]:
    return sorted((p for p in (run / "checkpoints").iterdir() if p.name.isdigit()), key=lambda p: int(p.name))


def damage(run: Path, kind: str, data: bytes, cut: int) -> None:
    """One damage of the kinds a crash, a full disk, a careless hand or another program leave."""
    files = {"config": run / "config.yaml", "returns": run / "returns.csv", "outcomes": run / "outcomes.csv",
             "bf": run / "bf.dat", "bf.sha256": run / "bf.sha256", "keep": run / "checkpoint.json",
             "summary": run / "summary.json"}
    last = _steps(run)[-1]
    if kind.startswith("garble:"):
        files[kind[7:]].write_bytes(data)
    elif kind.startswith("truncate:"):
        f = files[kind[9:]]
        f.write_bytes(f.read_bytes()[: cut % max(f.stat().st_size, 1)])
    elif kind.startswith("remove:"):
        files[kind[7:]].unlink()
    elif kind == "link:config":
        files["config"].unlink()
        files["config"].symlink_to("/dev/null")
    elif kind == "step:remove-last":
        shutil.rmtree(last)
    elif kind == "step:no-commit":
        (last / "commit_success.txt").unlink(missing_ok=True)
    elif kind == "step:no-state":
        shutil.rmtree(last / "state")
    elif kind == "step:truncate-array":
        arrays = sorted(p for p in (last / "state").rglob("*") if p.is_file() and p.stat().st_size > 0)
        if arrays:  # none left when an earlier damage removed the state
            f = arrays[cut % len(arrays)]
            f.write_bytes(f.read_bytes()[: cut % f.stat().st_size])
    elif kind == "step:foreign":
        (run / "checkpoints" / str(int(last.name) + 7)).mkdir()
        (run / "checkpoints" / str(int(last.name) + 7) / "notes.txt").write_bytes(data)
    elif kind == "step:tmp":
        (run / "checkpoints" / f"{int(last.name) + 1}.orbax-checkpoint-tmp-3").mkdir()
    elif kind == "step:file":
        (run / "checkpoints" / "README").write_bytes(data)
    else:
        raise AssertionError(kind)


KINDS = ["garble:config", "garble:returns", "garble:bf", "garble:bf.sha256", "garble:keep", "garble:summary",
         "truncate:config", "truncate:returns", "truncate:outcomes", "truncate:bf", "remove:config", "remove:bf",
         "remove:bf.sha256", "remove:keep", "link:config", "step:remove-last", "step:no-commit", "step:no-state",
         "step:truncate-array", "step:foreign", "step:tmp", "step:file"]
FUZZ = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def _damaged_folder_works_or_one_line(finished_run, tmp_path, capsys, kinds, data, cut, command):
    run = tmp_path / f"r{abs(hash((tuple(kinds), data, cut))) % 10**9}"
    shutil.rmtree(run, ignore_errors=True)  # left by an example that failed (hypothesis replays it)
    shutil.copytree(finished_run, run, symlinks=True)
    for kind in kinds:
        damage(run, kind, data, cut)
    capsys.readouterr()
    if command == "evaluate":
        rc = evaluate([f"run={run}", "episodes=1", "pictures=false"])
    else:
        rc = train_main([f"resume={run}", "progress=false"])
    works_or_one_line(rc, capsys.readouterr().err)
    shutil.rmtree(run)


DAMAGES = dict(kinds=st.lists(st.sampled_from(KINDS), min_size=1, max_size=2, unique=True),
               data=st.binary(max_size=40), cut=st.integers(0, 10**6), command=st.sampled_from(["resume", "evaluate"]))


@pytest.mark.slow
@settings(max_examples=3, **FUZZ)  # ~10 s per example (an evaluation compiles its roll-out)
@given(**DAMAGES)
def test_a_damaged_run_folder_works_or_is_one_line(finished_run, tmp_path, capsys, kinds, data, cut, command):
    _damaged_folder_works_or_one_line(finished_run, tmp_path, capsys, kinds, data, cut, command)


@pytest.mark.slow
@settings(max_examples=80, **FUZZ)
@given(**DAMAGES)
def test_many_damaged_run_folders_work_or_are_one_line(finished_run, tmp_path, capsys, kinds, data, cut, command):
    _damaged_folder_works_or_one_line(finished_run, tmp_path, capsys, kinds, data, cut, command)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_each_damage_works_or_is_one_line(kind, finished_run, tmp_path, capsys):
    for command in ("resume", "evaluate"):
        _damaged_folder_works_or_one_line(finished_run, tmp_path, capsys, [kind], b"\xff\x00garbage: [", 123,
                                          command)


# -- the environment -------------------------------------------------------------------------------
def _train_script(tmp_path: Path, env_extra: dict, close_stdout: bool = False):
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": str(REPO), **env_extra}
    p = subprocess.Popen([sys.executable, str(REPO / "scripts" / "train.py"), "seeds=2", "episodes=3", "chunk=50",
                          "progress=false", f"out={tmp_path / 'runs'}", "name=r"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)
    if close_stdout:
        p.stdout.close()
        err = p.stderr.read()
        p.wait(timeout=600)
        return p.returncode, err
    _, err = p.communicate(timeout=600)
    return p.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("case", ["JAX_PLATFORMS=tpu", "JAX_PLATFORMS=cpu,bogus", "JAX_PLATFORMS= ",
                                  "XDG_CACHE_HOME=<file>", "JAX_COMPILATION_CACHE_DIR=<file>/x",
                                  "WFJAX_CACHE=<file>", "closed stdout"])
def test_an_odd_environment_works_or_is_one_line(case, tmp_path):
    (tmp_path / "file").write_text("")
    env = {}
    if "=" in case:
        key, value = case.split("=", 1)
        env[key] = value.replace("<file>", str(tmp_path / "file"))
    rc, err = _train_script(tmp_path, env, close_stdout=case == "closed stdout")
    works_or_one_line(rc, "\n".join(line for line in err.splitlines() if "Matplotlib" not in line
                                    and "matplotlib" not in line))
    if "CACHE" in case or case == "closed stdout":
        assert rc == 0 and (tmp_path / "runs" / "r" / "summary.json").is_file(), err
