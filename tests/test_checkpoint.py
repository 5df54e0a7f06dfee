"""Checkpoints, resume and their faults (issue 5): orbax save / restore of the whole carry, a resumed
run identical to an uninterrupted one, one-line errors, atomic saves under SIGKILL."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from wfjax.core import ngnet
from wfjax.io import checkpoint as ck
from wfjax.cli.train import compose, train_main
from wfjax.cli.run import Run
from wfjax.train.state import Carry
from _shared import shared_once  # noqa: E402


ARGS = ["seeds=3", "episodes=30", "chunk=50", "progress=false"]
CKPT = {"every_episodes": 10, "every_chunks": 0, "keep": 3, "min_interval_s": 0}
TABLES = ("returns.csv", "lengths.csv", "outcomes.csv")


class Stop(Exception):
    pass


def make_run(tmp: Path, name: str, extra=()) -> Run:
    cfg = compose(ARGS + list(extra) + [f"out={tmp}", f"name={name}"])
    return Run(cfg, tmp / name)


def build_runs(tmp: Path) -> None:
    """Run A uninterrupted; run B stopped by Ctrl-C (KeyboardInterrupt from the hook) after 60
    chunks, then resumed from its run folder through the CLI."""
    a = make_run(tmp, "a")
    a.train(progress=False, checkpoint=CKPT)
    b = make_run(tmp, "b")

    def hook(carry, chunks):
        if chunks == 60:
            raise KeyboardInterrupt

    with pytest.raises(ck.TrainingInterrupted) as info:
        b.train(progress=False, checkpoint=CKPT, on_chunk=hook)
    assert info.value.step == 60
    steps = b.checkpoints(create=False).steps()
    assert b.restore(60)[1]["reason"] == "interrupt"
    (tmp / "interrupted_steps.json").write_text(json.dumps(steps))
    assert train_main([f"resume={tmp / 'b'}", "progress=false"]) == 0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = shared_once(tmp_path_factory, "ckpt-runs", build_runs)
    return tmp, Run.from_dir(tmp / "a"), json.loads((tmp / "interrupted_steps.json").read_text())


@pytest.mark.slow
def test_resumed_run_is_identical(runs):
    tmp, a, interrupted_steps = runs
    assert interrupted_steps[-1] == 60
    for name in TABLES:
        assert (tmp / "a" / name).read_text() == (tmp / "b" / name).read_text(), name
    # final checkpoints hold identical carries
    ca, _, sa = Run.from_dir(tmp / "a").restore()
    cb, meta, sb = Run.from_dir(tmp / "b").restore()
    assert sa == sb and meta["reason"] == "final"
    for x, y in zip(jax.tree.leaves(ca), jax.tree.leaves(cb)):
        assert x.dtype == y.dtype and np.array_equal(np.asarray(x), np.asarray(y))


def test_ctrl_c_writes_the_logs_of_the_completed_episodes(runs, tmp_path):
    """A real SIGINT during chunk 20: the chunk finishes, checkpoint 20 is saved and the logs hold
    the episodes every learner has completed (the uninterrupted run's first rows), the summary
    saying stopped_by_interrupt; no map.png (no greedy rollouts after a Ctrl-C)."""
    tmp, _, _ = runs
    c = make_run(tmp_path, "c")

    def hook(carry, chunks):
        if chunks == 20:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(ck.TrainingInterrupted) as info:
        c.train(progress=False, checkpoint=CKPT, on_chunk=hook)
    assert info.value.step == 20
    assert str(info.value) == (f"interrupted: checkpoint step 20 saved in {tmp_path / 'c' / 'checkpoints'}; "
                               f"continue with python scripts/train.py resume={tmp_path / 'c'}")
    _, meta, _ = c.restore(20)
    done = meta["episodes_min"]
    assert meta["reason"] == "interrupt" and 0 < done < 30
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary["stopped_by_interrupt"] is True and "stopped_by_time_limit" not in summary
    assert summary["episodes_completed"] == done and summary["chunks"] == 20 and summary["checkpoints"] == [20]
    for name in TABLES:
        rows = (tmp_path / "c" / name).read_text().splitlines()
        assert rows == (tmp / "a" / name).read_text().splitlines()[: done + 1], name
    assert (tmp_path / "c" / "curve.png").exists() and not (tmp_path / "c" / "map.png").exists()


@pytest.mark.slow
def test_time_limit_stops_at_the_first_boundary_past_it(runs, tmp_path):
    tmp, _, _ = runs
    c = make_run(tmp_path, "c")
    summary = c.train(progress=False, checkpoint=CKPT, time_limit=1e-9)
    _, meta, step = c.restore()
    assert step == summary["chunks"] == 1 and meta["reason"] == "final"
    assert summary["stopped_by_time_limit"] is True and "stopped_by_interrupt" not in summary
    assert summary["episodes_completed"] == meta["episodes_min"]
    rows = max(meta["episodes_min"], 1)  # the logs show at least one episode
    assert (tmp_path / "c" / "returns.csv").read_text().splitlines() == \
        (tmp / "a" / "returns.csv").read_text().splitlines()[: rows + 1]


def test_second_ctrl_c_stops_at_once_without_saving(tmp_path):
    c = make_run(tmp_path, "c")

    def hook(carry, chunks):
        if chunks == 3:  # before the first periodic checkpoint (10 episodes)
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(ck.TrainingInterrupted) as info:
        c.train(progress=False, checkpoint=CKPT, on_chunk=hook)
    assert info.value.step is None and str(info.value) == "interrupted at once: no checkpoint was saved"
    assert c.checkpoints(create=False).steps() == [] and not (tmp_path / "c" / "summary.json").exists()


def test_checkpoint_holds_whole_carry_and_config(runs):
    tmp, a, _ = runs
    ckpts = a.checkpoints(create=False)
    steps = ckpts.steps()
    assert len(steps) == 3  # keep=3
    carry, meta, step = a.restore(steps[0])
    ref = a.abstract_carry()
    assert jax.tree.structure(carry) == jax.tree.structure(ref)
    for x, r in zip(jax.tree.leaves(carry), jax.tree.leaves(ref)):
        assert x.shape == r.shape and x.dtype == r.dtype
    assert meta["config_hash"] == ck.config_hash(a.resolved) and meta["config"]["seeds"] == 3
    assert meta["reason"] == "periodic" and meta["episodes_min"] >= 10 and meta["chunks"] == step
    assert int(np.asarray(carry[0].episode).min()) == meta["episodes_min"]


def test_resume_rejects_other_overrides(runs, capsys, tmp_path):
    tmp, _, _ = runs
    shutil.copytree(tmp / "b", tmp_path / "b")
    assert train_main([f"resume={tmp_path / 'b'}", "seeds=5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "seeds" in err and len(err.splitlines()) == 1
    # matching overrides are accepted (the run is complete: nothing left to train, logs rewritten)
    assert train_main([f"resume={tmp_path / 'b'}", "seeds=3", "episodes=30", "chunk=50", "progress=false"]) == 0
    assert (tmp_path / "b" / "returns.csv").read_text() == (tmp / "b" / "returns.csv").read_text()


@pytest.mark.parametrize("case", ["missing_dir", "no_checkpoints", "not_a_run"])
def test_missing_inputs_are_one_line_errors(tmp_path, capsys, case):
    path = tmp_path / "nope"
    if case == "no_checkpoints":
        make_run(tmp_path, "nope").write_start()
    elif case == "not_a_run":
        path.mkdir()
    assert train_main([f"resume={path}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err


def test_shape_mismatch_is_detected(runs, tmp_path):
    tmp, a, _ = runs
    other = make_run(tmp_path, "x", ["seeds=2"])
    ckpts = a.checkpoints(create=False)
    with pytest.raises(ck.CheckpointError, match="another config"):
        ckpts.restore(other.abstract_carry(), config=other.resolved)
    with pytest.raises(ck.CheckpointError, match=r"does not match the run's shapes: .*\[3\].*\[2\]"):
        ckpts.restore(other.abstract_carry())


def test_corrupt_and_partial_checkpoints(runs, tmp_path):
    tmp, _, _ = runs
    shutil.copytree(tmp / "a", tmp_path / "a")
    run = Run.from_dir(tmp_path / "a")
    ckpts = run.checkpoints(create=False)
    steps = ckpts.steps()
    root = ckpts.path
    # a save killed before its rename: an orbax tmp folder of a newer step is ignored
    shutil.copytree(root / str(steps[-1]), root / f"{steps[-1] + 7}.orbax-checkpoint-tmp-123")
    # a step folder without its commit file (partial) is not a checkpoint either
    shutil.copytree(root / str(steps[-1]), root / str(steps[-1] + 9))
    (root / str(steps[-1] + 9) / ck.COMMIT_FILE).unlink()
    assert ckpts.steps() == steps
    _, _, got = run.restore()
    assert got == steps[-1]
    with pytest.raises(ck.CheckpointError, match="incomplete"):
        run.restore(steps[-1] + 9)
    # corrupt the newest complete step's array data: explicit step fails, latest falls back
    for f in (root / str(steps[-1]) / "state").rglob("*"):
        if f.is_file() and f.parent.name == "d":
            f.write_bytes(b"garbage")
    with pytest.raises(ck.CheckpointError, match="corrupt|unreadable"):
        run.restore(steps[-1])
    _, _, got = run.restore()
    assert got == steps[-2]
    # metadata missing
    shutil.rmtree(root / str(steps[-2]) / "meta")
    assert steps[-2] not in ckpts.steps()


KILLER = textwrap.dedent("""
    import sys
    import numpy as np
    from wfjax.io import checkpoint as ck
    ckpts = ck.Checkpoints(sys.argv[1], keep=None)
    tree = {"w": np.arange(2_000_000, dtype=np.float32), "k": np.arange(7, dtype=np.uint32)}
    for s in range(1, 100000):
        tree["k"] = tree["k"] + 1
        ckpts.save(s, tree, {"n": s})
        print(s, flush=True)
""")


def _proc_state(pid: int) -> str:
    """The state letter of a process in /proc (R, S, T stopped, Z zombie, ...)."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]


def test_sigkill_during_save_keeps_latest_readable(tmp_path):
    """A process SIGKILLed while orbax writes a step leaves only a tmp folder: every listed step
    restores, the newest complete one is the latest, and saving goes on from there."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    p = subprocess.Popen([sys.executable, "-c", KILLER, str(tmp_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, env=env)
    root = tmp_path / "checkpoints"
    while True:  # three complete saves first
        line = p.stdout.readline()
        assert line or p.poll() is None, f"the saving process ended early (exit code {p.wait()})"
        if line and int(line) >= 3:
            break
    deadline = time.time() + 30
    while time.time() < deadline:  # stop the saver inside a save (its tmp folder exists), seen while it is stopped
        if list(root.glob("*.orbax-checkpoint-tmp*")):
            p.send_signal(signal.SIGSTOP)
            while _proc_state(p.pid) != "T":  # until it has really stopped (a zombie would be "Z")
                assert p.poll() is None, f"the saver ended instead of stopping (exit code {p.returncode})"
                assert time.time() < deadline, "the saver did not stop within the deadline"
                time.sleep(0.0001)
            if list(root.glob("*.orbax-checkpoint-tmp*")):
                break
            p.send_signal(signal.SIGCONT)  # that save finished in between: try the next one
        time.sleep(0.0005)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert list(root.glob("*.orbax-checkpoint-tmp*")), "the kill did not land inside a save"
    ckpts = ck.Checkpoints(tmp_path, keep=None, create=False)
    steps = ckpts.steps()
    assert steps == list(range(1, len(steps) + 1)) and len(steps) >= 3
    abstract = {"w": jax.ShapeDtypeStruct((2_000_000,), np.float32), "k": jax.ShapeDtypeStruct((7,), np.uint32)}
    for s in steps:
        tree, meta, got = ckpts.restore(abstract, s)
        assert got == s and meta["n"] == s and np.array_equal(tree["k"], np.arange(7) + s)
    assert ckpts.restore(abstract)[2] == steps[-1]
    ckpts.save(steps[-1] + 1, {"w": np.zeros(2_000_000, np.float32), "k": np.zeros(7, np.uint32)}, {"n": 0})
    assert ckpts.latest() == steps[-1] + 1


# -- issue 14 ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_resume_compares_overrides_with_the_runs_own_config(runs, capsys, tmp_path):
    """An override equal to the run's own value (method=wfdcob on a WF-DCOB run, episodes=30 where
    the default is 1000) or its own out= is accepted; another method is named as the method."""
    tmp, _, _ = runs
    shutil.copytree(tmp / "b", tmp_path / "b")
    d = tmp_path / "b"
    assert train_main([f"resume={d}", "method=wfdcob", f"out={tmp_path}", "name=b", "episodes=30",
                       "learner.alpha0=0.7", "progress=false"]) == 0
    capsys.readouterr()
    assert train_main([f"resume={d}", "method=dcob"]) == 2
    err = capsys.readouterr().err.strip()
    assert "method=dcob" in err and "wfdcob" in err and "method.C" not in err and len(err.splitlines()) == 1, err
    assert train_main([f"resume={d}", "episodes=29"]) == 2
    err = capsys.readouterr().err.strip()
    assert "episodes=29 is fewer than the run's 30" in err and len(err.splitlines()) == 1, err
    assert train_main([f"resume={d}", "episodes=31", "seeds=4"]) == 2  # more episodes, but another batch
    err = capsys.readouterr().err.strip()
    assert "seeds: 3 vs 4" in err and "episodes= may grow" in err, err
    assert train_main([f"resume={d}", "name=other"]) == 2
    assert "name=other" in capsys.readouterr().err
    assert train_main([f"resume={d}", "time_limit_s=1000", "on_nonfinite=drop", "progress=false"]) == 0


@pytest.mark.slow
def test_resume_extends_a_run_as_if_asked_for_more_episodes_from_the_start(runs, tmp_path):
    """``resume=DIR episodes=N`` above the run's 30: every learner trains on to N episodes, with
    the per-episode tables of a run asked for N from the start; config.yaml then says N, and a
    checkpoint from before the extension restores with its own episodes, in buffers of N."""
    tmp, a, _ = runs
    shutil.copytree(tmp / "a", tmp_path / "x")
    before = a.checkpoints(create=False).steps()
    assert train_main([f"resume={tmp_path / 'x'}", "episodes=45", "progress=false"]) == 0
    straight = Run(compose(["seeds=3", "episodes=45", "chunk=50", f"out={tmp_path}", "name=y"]), tmp_path / "y")
    straight.train(progress=False)
    for name in TABLES:
        assert (tmp_path / "x" / name).read_text() == (tmp_path / "y" / name).read_text(), name
    assert len((tmp_path / "x" / "returns.csv").read_text().splitlines()) == 46
    x = Run.from_dir(tmp_path / "x")
    assert x.loop.episodes == 45 and "episodes: 45\n" in (tmp_path / "x" / "config.yaml").read_text()
    old = [s for s in x.checkpoints(create=False).steps() if s in before]
    assert old, "the extension's final save should keep older steps (keep=3)"
    carry, meta, _ = x.restore(old[-1])
    ref = a.restore(old[-1])[0]
    assert meta["episodes_target"] == 30 and carry[1].returns.shape == (3, 45)
    got, want = np.asarray(carry[1].returns), np.asarray(ref[1].returns)
    assert np.array_equal(got[:, :30], want) and not got[:, 30:].any()
    for u, v in zip(jax.tree.leaves(carry[0]), jax.tree.leaves(ref[0])):
        assert np.array_equal(np.asarray(u), np.asarray(v))


def test_extending_finishes_the_padding_learners_again(tmp_path):
    """A stored batch padded for another device count (here 3 learners + 1 padding learner, which
    stopped at the old 30 episodes) gets buffers of the new 45 and its padding learner finished at
    45, so that it does not train; the real learners keep their state."""
    short = make_run(tmp_path, "s")
    L, rec = short.init()
    four = jax.tree.map(lambda a: np.concatenate([np.asarray(a), np.asarray(a)[:1]]), (L, rec))
    four[0].ep.n[3] = 30  # as init() leaves a padding learner
    long = Run(compose(["seeds=3", "episodes=45", "chunk=50", f"out={tmp_path}", "name=l"]), tmp_path / "l")
    out = long.extend(Carry(*four))
    L4, rec4 = out
    assert rec4.returns.shape == rec4.lengths.shape == rec4.outcomes.shape == (4, 45)
    assert rec4.outcomes.dtype == rec.outcomes.dtype
    assert np.asarray(L4.ep.n).tolist() == [0, 0, 0, 45]
    for u, v in zip(jax.tree.leaves(L4.agent), jax.tree.leaves(four[0].agent)):
        assert np.array_equal(np.asarray(u), v)
    assert jax.tree.leaves(long.repad(out))[0].shape[0] == 3


def test_the_cpu_device_count_is_recorded_not_compared(runs, tmp_path):
    """config.yaml records the CPU devices the run trained on (here: one); a run recorded
    with another count (or with null, as before the auto default) rebuilds and restores unchanged,
    since the count says how the run was trained, not what it is."""
    tmp, a, _ = runs
    assert a.resolved["cpu_devices"] == a.mesh.devices.size == 1
    assert "cpu_devices: 1\n" in (tmp / "a" / "config.yaml").read_text()
    ref = a.restore()[0]
    for recorded in ("3", "null"):
        shutil.copytree(tmp / "a", tmp_path / recorded)
        path = tmp_path / recorded / "config.yaml"
        path.write_text(path.read_text().replace("cpu_devices: 1\n", f"cpu_devices: {recorded}\n"))
        carry = Run.from_dir(tmp_path / recorded).restore()[0]
        assert all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(carry), jax.tree.leaves(ref)))
    assert ck.config_hash({**a.resolved, "cpu_devices": 3}) == ck.config_hash(a.resolved)
    assert ck.config_hash({**a.resolved, "seeds": 4}) != ck.config_hash(a.resolved)


@pytest.mark.slow
def test_corrupt_final_step_is_replaced_on_resume(runs, tmp_path):
    """A final checkpoint with truncated data files: resume retrains from the step before, and the
    save replaces the unreadable step (moved aside) instead of skipping its existing folder; the
    warnings are one line each (no TensorStore spec)."""
    tmp, _, _ = runs
    shutil.copytree(tmp / "a", tmp_path / "a")
    run = Run.from_dir(tmp_path / "a")
    ckpts = run.checkpoints(create=False)
    last = ckpts.latest()
    ref = Run.from_dir(tmp / "a").restore(last)[0]
    for f in (ckpts.path / str(last) / "state").glob("ocdbt.process_*/d/*"):  # the array data files
        f.write_bytes(f.read_bytes()[:10])
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    p = subprocess.run([sys.executable, str(Path(__file__).resolve().parents[1] / "scripts" / "train.py"),
                        f"resume={tmp_path / 'a'}", "progress=false"], capture_output=True, text=True, env=env,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "trying an older checkpoint" in p.stderr and "moved unreadable checkpoint" in p.stderr
    assert "bound method" not in p.stderr and "Exception ignored" not in p.stderr and "TensorStore({" not in p.stderr
    assert all(len(line) < 400 for line in p.stderr.splitlines()), p.stderr
    carry, meta, step = Run.from_dir(tmp_path / "a").restore()
    assert step == last and meta["reason"] == "final"
    for x, y in zip(jax.tree.leaves(carry), jax.tree.leaves(ref)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    assert (ckpts.path / f"unreadable-{last}-0").is_dir()


def test_unretrieved_read_failures_of_orbax_are_not_logged(caplog):
    """When several reads of a corrupt checkpoint fail, asyncio logs the ones nobody retrieved
    ("Task exception was never retrieved", a traceback and TensorStore's multi-line spec; seen in CI
    at cea010c). The checkpoint module drops exactly those records; other task failures still log."""
    import asyncio
    import gc
    import logging

    async def fail(msg):
        raise Exception(msg)

    def orphan(msg):
        loop = asyncio.new_event_loop()
        task = loop.create_task(fail(msg))
        loop.run_until_complete(asyncio.sleep(0))
        assert task.done()
        loop.close()
        del task
        gc.collect()

    spec = "Encountered error while reading array index. See full TensorStore details: <bound method x.spec of TensorStore({\n 'base': {}})>."
    log = logging.getLogger("asyncio")
    saved = list(log.filters)
    try:
        log.filters[:] = [f for f in saved if not isinstance(f, ck._OrbaxPendingReads)]
        def logged(msg):
            caplog.clear()
            orphan(msg)
            return "\n".join(r.getMessage() for r in caplog.records if r.name == "asyncio")

        assert "TensorStore({" in logged(spec)  # the report the filter exists for
        ck._quiet_orbax_asyncio()
        ck._quiet_orbax_asyncio()
        assert sum(isinstance(f, ck._OrbaxPendingReads) for f in log.filters) == 1
        assert logged(spec) == ""
        assert "some other failure" in logged("some other failure")
        caplog.clear()
        log.error("Task was destroyed but it is pending!\ntask: <Task pending coro=<_read() running at "
                  "/x/site-packages/orbax/checkpoint/_src/serialization/serialization.py:320>>")
        log.error("Task was destroyed but it is pending!\ntask: <Task pending coro=<mine() running at /x/y.py:1>>")
        assert [r.getMessage()[-14:] for r in caplog.records if r.name == "asyncio"] == ["at /x/y.py:1>>"]
    finally:
        log.filters[:] = saved


def test_closed_loop_callbacks_of_orbax_reads_are_not_reported(monkeypatch):
    """A TensorStore read finishing after orbax closed the restore's event loop raises "Event loop is
    closed" in a foreign thread (an unraisable exception without an object); the checkpoint module's
    hook drops it and passes any other unraisable exception on."""
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    ck._quiet_orbax_unraisable()
    ck._quiet_orbax_unraisable()
    U = type("U", (), {})

    def unraisable(obj, exc):
        u = U()
        u.object, u.exc_value, u.exc_type = obj, exc, type(exc)
        sys.unraisablehook(u)
        return u

    unraisable(None, RuntimeError("Event loop is closed"))
    other = [unraisable(None, RuntimeError("something else")), unraisable(len, RuntimeError("Event loop is closed"))]
    assert seen == other


def test_save_keeps_a_readable_step_it_did_not_write(tmp_path):
    tree = {"w": np.arange(5, dtype=np.float32)}
    ck.Checkpoints(tmp_path, keep=None).save(1, tree, {"n": 1})
    again = ck.Checkpoints(tmp_path, keep=None)
    again.save(1, {"w": np.zeros(5, np.float32)}, {"n": 2})  # readable: kept
    assert again.read_meta(1)["n"] == 1 and not list(again.path.glob("unreadable-*"))


def test_basis_files_are_recorded_so_that_a_run_folder_resumes_from_any_checkout(tmp_path, monkeypatch):
    """A task's set from the package's data folder is named by its file name, a ``bf=`` file by its
    absolute path (even when given relative to the cwd), and ``config_from_resolved`` turns each back
    into the config that loads the same file; relative paths of older run folders stay ``bf=`` paths."""
    from wfjax.cli.config import make_basis

    net = ngnet.grid_set(jax.random.PRNGKey(0), per_axis=3)
    ngnet.save_dat(net, tmp_path / "mine.dat")
    monkeypatch.chdir(tmp_path)
    _, given = make_basis({}, "mine.dat")
    assert given == {"kind": "file", "path": str(tmp_path / "mine.dat")}
    assert ck.config_from_resolved({"bf": given})["bf"] == str(tmp_path / "mine.dat")
    task = {"bf": {"kind": "file", "path": "humanoid_bubble300.dat"}}
    if not ngnet.package_data("humanoid_bubble300.dat").is_file():
        pytest.skip("the package's humanoid_bubble300.dat is absent")
    loaded, own = make_basis(task, None)
    assert own == task["bf"] and loaded.size == 300
    cfg = ck.config_from_resolved({"bf": own, "task": {"name": "jump"}})
    assert cfg["bf"] is None and cfg["task"]["bf"] == own
    # older run folders: a package file by another checkout's absolute path, a bf= file relative to the cwd
    other = {"kind": "file", "path": "/elsewhere/wfjax/data/humanoid_bubble300.dat"}
    assert ck.config_from_resolved({"bf": other, "task": {"name": "jump"}})["task"]["bf"] == own
    assert ck.normalize({"bf": other}) == ck.normalize({"bf": own})
    assert ck.config_from_resolved({"bf": {"kind": "file", "path": "mine.dat"}})["bf"] == "mine.dat"


# -- issue 15: the learner state in named parts, the stored layout unchanged ------------------------
COMMITTED = Path(__file__).resolve().parents[1] / "results" / "jump" / "wf50"  # a Fig. 5 run (keep=1)


def _at(tree, path):
    for k in path:
        tree = tree[k]
    return tree


@pytest.mark.slow
def test_committed_checkpoint_restores_into_the_named_state_and_continues(tmp_path):
    """A committed Fig. 5 checkpoint (written with the flat 21-field learner state and the humanoid
    state of the "flags" layout) restores into the nested state: every stored field, read back raw
    by its stored name, is the field that ``ck.STORED`` maps it to, the jump's task state the
    stored head_hit / limb_hit, its reward-term sums 0; the learners then train on and their greedy
    policy evaluates."""
    from wfjax.train import state, trainer as training
    from wfjax.train.rollout import rollouts

    if not (COMMITTED / "checkpoints").is_dir():
        pytest.skip(f"no committed checkpoint at {COMMITTED}")
    cfg = ck.load_config(COMMITTED)
    assert ck.package_name(cfg["bf"]) == {"kind": "file", "path": "humanoid_bubble300.dat"}  # any checkout
    if not ngnet.package_data(ck.package_name(cfg["bf"])["path"]).is_file():
        pytest.skip(f"the run's basis functions {cfg['bf']['path']} are absent")
    run_dir = tmp_path / "wf50"  # a copy: nothing is written under results/
    run_dir.mkdir()
    shutil.copy(COMMITTED / "config.yaml", run_dir)
    shutil.copytree(COMMITTED / "checkpoints", run_dir / "checkpoints")
    run = Run.from_dir(run_dir)
    carry, meta, step = run.restore()
    assert isinstance(carry, state.Carry) and isinstance(carry.learners, state.LearnerState)
    ckpts = run.checkpoints(keep=None, create=False)
    raw = ckpts.manager.restore(step, args=ckpts.ocp.args.Composite(state=ckpts.ocp.args.StandardRestore()))["state"]
    assert set(raw) == {"0", "1"} and set(raw["0"]) == set(ck.STORED)
    n = run.n  # the run's learners; a process with more CPU devices pads the batch after them
    for name, (part, field) in ck.STORED.items():
        got = getattr(carry.learners, part) if field is None else getattr(getattr(carry.learners, part), field)
        if name == "env":  # the fields stored by name; the task flags and term sums below
            got = {f.name: getattr(got, f.name) for f in dataclasses.fields(got) if f.name not in ("task", "terms")}
        for path, leaf in jax.tree_util.tree_flatten_with_path(got)[0]:
            if leaf.size:
                want = _at(raw["0"][name], [ck._key_name(k) for k in path])
                assert np.array_equal(np.asarray(leaf)[:n], np.asarray(want)), f"{name}{path}"
    for name in ("returns", "lengths", "outcomes"):
        assert np.array_equal(np.asarray(getattr(carry.records, name))[:n], np.asarray(raw["1"][name]))
    assert "terms" not in raw["1"] and np.all(np.isnan(np.asarray(carry.records.terms)))  # records before terms
    assert carry.records.terms.shape == carry.records.returns.shape + (3,)
    env, old = carry.learners.env, raw["0"]["env"]
    assert {"fall_armed", "head_hit", "limb_hit"} <= set(old) and "terms" not in old  # the "flags" layout
    assert set(env.task) == {"head_hit", "limb_hit"} and set(env.terms) == {"height", "head", "limb"}
    for k in env.task:
        assert np.array_equal(np.asarray(env.task[k])[:n], np.asarray(old[k])), k
    for k, v in env.terms.items():
        assert v.dtype == np.float32 and v.shape == env.reward_sum.shape and not np.any(np.asarray(v)), k
    L0 = carry.learners
    assert int(np.asarray(L0.episode).min()) == meta["episodes_min"]
    # train on: every learner keeps stepping, its counters and θ move on (the committed run has
    # finished its episodes, so the budget is raised here; records past the buffer are dropped)
    loop = dataclasses.replace(run.loop, episodes=run.loop.episodes + 100)
    trainer = training.Trainer(run.trainer.env, run.trainer.aset, run.trainer.lcfg, loop)
    after = jax.jit(lambda c: trainer.run_chunk(c, 60))(carry)
    L1 = after.learners
    steps0, steps1 = np.asarray(L0.env_steps)[:n], np.asarray(L1.env_steps)[:n]
    assert np.all(steps1 == steps0 + 60)  # the per-step schedule: one control step per iteration
    assert np.all(np.asarray(L1.episode)[:n] >= np.asarray(L0.episode)[:n]) and np.all(np.asarray(L1.bad_episode) < 0)
    moved = [not np.array_equal(np.asarray(a)[:n], np.asarray(b)[:n])
             for a, b in zip(jax.tree.leaves(L0.agent.params), jax.tree.leaves(L1.agent.params))]
    assert any(moved) and all(np.all(np.isfinite(np.asarray(a))) for a in jax.tree.leaves(L1.agent.params))
    # evaluate: greedy roll-outs of the continued learners
    params = jax.tree.map(lambda a: np.asarray(a)[:2], L1.agent.params)
    ep = rollouts(run.trainer, params, jax.random.split(jax.random.PRNGKey(0), 2)[:, None], 30)
    assert ep.returns.shape == (2, 1) and np.all(np.isfinite(ep.returns)) and np.all(ep.steps <= 30)
    assert np.all(ep.steps >= 1)


def _leaves(tree) -> dict:
    """``path -> leaf`` of a tree (paths as :func:`ck.leaf_table` names them)."""
    return dict(zip(ck.leaf_table(tree), jax.tree.leaves(tree)))


@pytest.mark.slow
@pytest.mark.parametrize("task", ["crawl", "jump"])
def test_a_humanoid_checkpoint_of_the_flags_layout_restores_with_its_task_flags(tmp_path, task):
    """A humanoid run's checkpoint in the current layout keeps the task's flags under the names of
    the earlier state (``env/fall_armed``; ``env/head_hit``, ``env/limb_hit``), adds ``env/terms`` and
    round-trips exactly. The same checkpoint rewritten by hand in the layout that wfjax wrote before
    the tasks had named reward terms (all three flags whatever the task, no term sums) restores into
    the current state: the task's flags are the stored ones, its term sums 0, every other leaf the
    stored one; the other task's flag is dropped."""
    from wfjax.core import basis
    from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM

    bf = tmp_path / "bf6.dat"
    ngnet.save_dat(basis.space_filling(6, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=3), bf)
    args = [f"task={task}", "method=dcob", "seeds=3", "episodes=4", "chunk=25", f"bf={bf}", "task.env.max_time=0.3",
            "physics=mujoco", f"out={tmp_path}", "name=new", "progress=false"]
    at_save = {}

    def hook(carry, chunks):
        if chunks == 3:  # mid-episode (75 control steps; episodes of at most 60)
            at_save["carry"] = jax.tree.map(np.array, carry)
            raise KeyboardInterrupt

    run = Run(compose(args), tmp_path / "new")
    with pytest.raises(ck.TrainingInterrupted):
        run.train(progress=False, checkpoint={"every_episodes": 100, "every_chunks": 0, "keep": 3,
                                              "min_interval_s": 0}, on_chunk=hook)
    carry, meta, step = Run.from_dir(tmp_path / "new").restore()
    for x, y in zip(jax.tree.leaves(carry), jax.tree.leaves(at_save["carry"]), strict=True):
        assert x.dtype == y.dtype and np.array_equal(np.asarray(x), y)  # the current layout round-trips
    env = carry.learners.env
    flags = {"crawl": ("fall_armed",), "jump": ("head_hit", "limb_hit")}[task]
    assert set(env.task) == set(flags) and set(env.terms) == set(run.env.reward_terms)
    total = sum(np.asarray(v, np.float64) for v in env.terms.values())
    assert task == "jump" or np.any(total != 0)  # jump: 0 while standing, until a take-off or an end
    np.testing.assert_allclose(total, np.asarray(env.reward_sum), rtol=1e-4, atol=1e-4)  # the terms add up
    ckpts = ck.Checkpoints(tmp_path / "new", keep=None, create=False)
    raw = ckpts.manager.restore(step, args=ckpts.ocp.args.Composite(state=ckpts.ocp.args.StandardRestore()))["state"]
    fields = {f.name for f in dataclasses.fields(env)} - {"task", "terms"}
    assert set(raw["0"]["env"]) == fields | set(flags) | {"terms"}
    assert set(raw["0"]["env"]["terms"]) == set(run.env.reward_terms)

    # the same state in the earlier layout, each flag the opposite of the task's (a flag the task
    # does not keep: alternating), written through orbax into a copy of the run folder
    n = np.asarray(env.done).shape[0]
    old_env = {k: v for k, v in raw["0"]["env"].items() if k in fields}
    for k in ("fall_armed", "head_hit", "limb_hit"):
        old_env[k] = ~np.asarray(raw["0"]["env"][k]) if k in flags else np.arange(n) % 2 == 0
    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(tmp_path / "new" / "config.yaml", old)
    named = {"0": {**raw["0"], "env": old_env}, "1": raw["1"]}
    writer = ck.Checkpoints(old, keep=None)
    writer.manager.save(step, args=writer.ocp.args.Composite(state=writer.ocp.args.StandardSave(named),
                                                             meta=writer.ocp.args.JsonSave(meta)))
    writer.manager.wait_until_finished()
    writer.close()
    got, _, got_step = Run.from_dir(old).restore()
    assert got_step == step
    genv = got.learners.env
    assert set(genv.task) == set(flags) and set(genv.terms) == set(run.env.reward_terms)
    for k in flags:
        assert genv.task[k].dtype == np.bool_ and np.array_equal(np.asarray(genv.task[k]), old_env[k]), k
    for k, v in genv.terms.items():
        assert v.dtype == np.float32 and v.shape == (n,) and not np.any(np.asarray(v)), k
    want, have = _leaves(carry), _leaves(got)
    assert set(want) == set(have)
    for path in want:
        if "/env/task/" not in path and "/env/terms/" not in path:
            assert np.array_equal(np.asarray(have[path]), np.asarray(want[path])), path
    assert ck.Checkpoints(old, keep=None, create=False).readable(step, got)  # a save at this step keeps it


FORMAT1_FIELDS = ("params", "trace", "hyper", "key", "env", "x", "phi", "choice", "u", "q_sel", "v_sel", "g_dq",
                  "g_rest", "exe", "R", "waiting", "ep_over", "episode", "ep_return", "ep_steps", "bad_episode",
                  "env_steps")  # the flat learner state that format-1 checkpoints hold


def test_stored_layout_maps_every_field_once(tmp_path):
    """The nested state and the stored flat layout map one to one: every leaf once, the names of
    format 1, and back to the same state; a carry saved and restored by orbax comes back equal."""
    run = make_run(tmp_path, "lay", ["method=wfdcob"])
    carry = run.init()
    flat = ck.stored(carry.learners)
    assert tuple(flat) == FORMAT1_FIELDS
    assert len(jax.tree.leaves(flat)) == len(jax.tree.leaves(carry.learners))
    back = ck.from_stored(flat)
    assert jax.tree.structure(back) == jax.tree.structure(carry.learners)
    assert all(a is b for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(carry.learners)))
    named = ck.to_named(carry)
    assert set(named) == {"0", "1"} and set(named["0"]) == set(FORMAT1_FIELDS)
    assert named["0"]["params"]["theta"] is carry.learners.agent.params.theta
    assert named["0"]["q_sel"] is carry.learners.choice.q and named["0"]["episode"] is carry.learners.ep.n
    ckpts = ck.Checkpoints(tmp_path / "lay", keep=None)
    ckpts.save(1, carry, {})
    got, _, _ = ckpts.restore(run.abstract_carry(), 1)
    assert jax.tree.structure(got) == jax.tree.structure(carry)
    for x, y in zip(jax.tree.leaves(got), jax.tree.leaves(carry)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
