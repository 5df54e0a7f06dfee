"""Issue 37 (docs/bad_input.md): a careless overwrite, preemption (SIGTERM, SIGHUP), a damaged
handler cache, an edited basis file, a full disk or a read-only folder lose nothing and answer in
one line."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from wfjax.cli.train import train_main
from _shared import TINY, one_line, train  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


# -- 1. overwrite=true clears only a run folder, never a link's target ---------------------------
def test_overwrite_does_not_follow_a_symlink_out_of_out(tmp_path, capsys):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "config.yaml").write_text("method: {name: wfdcob}\ntask: {name: nav}\n")  # even a run's
    (victim / "thesis.tex").write_text("years of work")
    out = tmp_path / "out"
    out.mkdir()
    (out / "r").symlink_to(victim)
    assert train(out, "name=r", "overwrite=true") == 2
    err = one_line(capsys.readouterr().err)
    assert "symbolic link" in err and str(out / "r") in err, err
    assert sorted(p.name for p in victim.iterdir()) == ["config.yaml", "thesis.tex"]


def test_overwrite_refuses_a_folder_that_is_not_a_run_folder(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "notes.txt").write_text("keep me")
    (tmp_path / "r" / "config.yaml").write_text("not: a run\n")
    assert train(tmp_path, "name=r", "overwrite=true") == 2
    err = one_line(capsys.readouterr().err)
    assert "not a wfjax run folder" in err and str(tmp_path / "r") in err, err
    assert (tmp_path / "r" / "notes.txt").read_text() == "keep me"


# -- 2. SIGTERM / SIGHUP act as Ctrl-C; the resumed run equals an uninterrupted one ---------------
SIG = ["seeds=2", "episodes=8", "chunk=50", "progress=false", "checkpoint.every_chunks=3",
       "checkpoint.every_episodes=0", "checkpoint.min_interval_s=0"]
TABLES = ("returns.csv", "lengths.csv", "outcomes.csv")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    from _shared import shared_once

    root = shared_once(tmp_path_factory, "reliab-sigterm-a", lambda p: train_main(SIG + [f"out={p}", "name=a"]))
    return root / "a"


def signal_during_chunk(monkeypatch, signum: int, chunk: int) -> None:
    """The compiled chunk sends ``signum`` to this process right after chunk ``chunk`` is dispatched
    (JAX runs it asynchronously: the signal lands while it computes)."""
    from wfjax.cli.run import Run

    compile_ = Run.compile

    def compile(self, carry):
        compiled, seconds = compile_(self, carry)
        calls = [0]

        def step(c):
            calls[0] += 1
            out = compiled(c)
            if calls[0] == chunk:
                os.kill(os.getpid(), signum)
            return out
        return step, seconds
    monkeypatch.setattr(Run, "compile", compile)


@pytest.mark.parametrize("signame", ["SIGTERM", pytest.param("SIGHUP", marks=pytest.mark.slow)])
def test_a_stop_signal_during_a_chunk_saves_and_resumes_bit_identically(signame, uninterrupted, tmp_path,
                                                                        monkeypatch, capsys):
    import signal

    signum = getattr(signal, signame)
    with monkeypatch.context() as m:
        signal_during_chunk(m, signum, 7)
        assert train_main(SIG + [f"out={tmp_path}", "name=b"]) == 128 + signum
    err = capsys.readouterr().err
    assert f"{signame}: finishing the running chunk" in err and "Traceback" not in err, err
    assert f"checkpoint step 7 saved" in err and f"resume={tmp_path / 'b'}" in err, err
    assert train_main([f"resume={tmp_path / 'b'}", "progress=false"]) == 0
    for name in TABLES:
        assert (tmp_path / "b" / name).read_bytes() == (uninterrupted / name).read_bytes(), name


def test_sigterm_during_a_save_keeps_the_save_and_resumes_bit_identically(uninterrupted, tmp_path, monkeypatch,
                                                                          capsys):
    import signal

    from wfjax.io import checkpoint as ck

    save = ck.Checkpoints.save

    def save_then_signal(self, step, carry, meta):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs inside the save
        save(self, step, carry, meta)

    with monkeypatch.context() as m:
        m.setattr(ck.Checkpoints, "save", save_then_signal)
        assert train_main(SIG + [f"out={tmp_path}", "name=b"]) == 143
    err = capsys.readouterr().err
    assert "checkpoint step 3 saved" in err and "Traceback" not in err, err  # the first periodic save (chunk 3)
    assert ck.saved_steps(tmp_path / "b") == [3]
    assert train_main([f"resume={tmp_path / 'b'}", "progress=false"]) == 0
    for name in TABLES:
        assert (tmp_path / "b" / name).read_bytes() == (uninterrupted / name).read_bytes(), name


def script(name: str, *args, env_extra=None):
    import subprocess
    import sys

    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": str(REPO), **(env_extra or {})}
    return subprocess.Popen([sys.executable, str(REPO / "scripts" / name), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)


@pytest.mark.slow
def test_a_second_sigterm_mid_chunk_stops_at_once_without_a_traceback(tmp_path):
    """Two SIGTERMs 0.3 s apart while long chunks train: exit 143 at once, one line naming the last
    checkpoint on disk, no KeyboardInterrupt traceback (none in JAX's gc callback either)."""
    import signal
    import time

    from wfjax.io.checkpoint import saved_steps

    p = script("train.py", "seeds=2", "episodes=100000", "chunk=20000", "progress=false", f"out={tmp_path}",
               "name=r", "checkpoint.every_chunks=1", "checkpoint.every_episodes=0", "checkpoint.min_interval_s=0")
    try:
        deadline = time.monotonic() + 240
        while not saved_steps(tmp_path / "r") and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.2)
        assert saved_steps(tmp_path / "r"), p.communicate()[1]
        p.send_signal(signal.SIGTERM)
        time.sleep(0.3)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 143, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    last = err.strip().splitlines()[-1]
    steps = saved_steps(tmp_path / "r")
    assert last == f"interrupted at once: not saved; the last checkpoint is step {steps[-1]}", err
    assert "SIGTERM: finishing the running chunk" in err, err


# -- 4. a run records its basis set; a changed bf= file is refused; bf.dat is never rewritten ------
@pytest.fixture(scope="module")
def bf_run(tmp_path_factory):
    """A finished tiny run trained with an external bf= file (a copy of a run's grid bf.dat)."""
    from _shared import shared_once

    def build(p):
        assert train(p, "name=grid") == 0
        (p / "mine.dat").write_bytes((p / "grid" / "bf.dat").read_bytes())
        assert train(p, "name=r", f"bf={p / 'mine.dat'}", "checkpoint.keep=null") == 0
    return shared_once(tmp_path_factory, "reliab-bf-run", build)


@pytest.mark.slow
@pytest.mark.xdist_group("reliab-bf")  # the first edits the shared bf= file for a moment
def test_a_changed_bf_file_is_refused_by_resume_and_evaluate(bf_run, tmp_path, capsys):
    import shutil

    from wfjax.cli.evaluate import main as evaluate
    from wfjax.io.runfiles import basis_digest
    from wfjax.core import ngnet

    run = tmp_path / "r"
    shutil.copytree(bf_run / "r", run)
    mine = bf_run / "mine.dat"
    assert (run / "bf.sha256").read_text().split()[0] == basis_digest(ngnet.load_dat(run / "bf.dat"))
    original = mine.read_text()
    edited = re.sub(r"val 0 \S+", "val 0 0.5", original, count=1)  # unit 0's mu[0]
    assert edited != original
    try:
        mine.write_text(edited)
        capsys.readouterr()
        assert train_main([f"resume={run}", "episodes=6", "progress=false"]) == 2
        err = one_line(capsys.readouterr().err)
        assert str(mine) in err and "are not those" in err and "bf.dat" in err, err
        assert evaluate([f"run={run}", "episodes=1"]) == 2
        err = one_line(capsys.readouterr().err)
        assert str(mine) in err and "are not those" in err, err
    finally:
        mine.write_text(original)


@pytest.mark.slow
@pytest.mark.xdist_group("reliab-bf")  # the first edits the shared bf= file for a moment
def test_a_resume_never_rewrites_the_runs_bf_dat(bf_run, tmp_path):
    import shutil

    run = tmp_path / "r"
    shutil.copytree(bf_run / "r", run)
    before = (run / "bf.dat").stat()
    assert train_main([f"resume={run}", "episodes=6", "progress=false"]) == 0
    after = (run / "bf.dat").stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)


# -- 5. checkpoint.keep is recorded and honoured by resumes ---------------------------------------
EVERY = ["checkpoint.every_chunks=1", "checkpoint.every_episodes=0", "checkpoint.min_interval_s=0"]


def interrupted_run(monkeypatch, out: Path, *args) -> Path:
    """A tiny run stopped by SIGTERM in chunk 3, one checkpoint per chunk."""
    import signal

    with monkeypatch.context() as m:
        signal_during_chunk(m, signal.SIGTERM, 3)
        assert train(out, "name=r", *EVERY, *args) == 143
    return out / "r"


def test_a_resume_keeps_the_runs_checkpoint_keep(tmp_path, monkeypatch):
    from wfjax.io.checkpoint import saved_steps

    run = interrupted_run(monkeypatch, tmp_path, "checkpoint.keep=null")
    assert saved_steps(run) == [1, 2, 3]
    assert train_main([f"resume={run}", "progress=false", *EVERY]) == 0
    steps = saved_steps(run)
    assert steps[:4] == [1, 2, 3, 4] and len(steps) > 3  # none pruned (the schema's default is 3)


@pytest.mark.slow
def test_a_resume_that_sets_checkpoint_keep_records_it(tmp_path, monkeypatch):
    from wfjax.io.checkpoint import saved_steps

    run = interrupted_run(monkeypatch, tmp_path, "checkpoint.keep=null")
    with monkeypatch.context() as m:
        import signal

        signal_during_chunk(m, signal.SIGTERM, 1)  # chunk 4 of the run
        assert train_main([f"resume={run}", "progress=false", "checkpoint.keep=2", *EVERY]) == 143
    assert saved_steps(run) == [3, 4]
    assert train_main([f"resume={run}", "progress=false", *EVERY]) == 0
    assert len(saved_steps(run)) == 2


# -- 3. the cached C++ physics handler is verified and rebuilt when damaged -----------------------
def test_the_handler_cache_lives_under_xdg_cache_home(monkeypatch, tmp_path):
    from wfjax.envs import mj_ffi

    monkeypatch.delenv("WFJAX_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert mj_ffi._cache_dir() == tmp_path / "xdg" / "wfjax"
    monkeypatch.setenv("WFJAX_CACHE", str(tmp_path / "mine"))
    assert mj_ffi._cache_dir() == tmp_path / "mine"


def test_a_cached_handler_whose_content_changed_is_refused(tmp_path):
    import hashlib

    from wfjax.envs import mj_ffi

    so = tmp_path / "mj_ffi-x.so"
    so.write_bytes(b"\x7fELF" + bytes(1000))
    (tmp_path / "mj_ffi-x.so.sha256").write_text(hashlib.sha256(so.read_bytes()).hexdigest() + "  mj_ffi-x.so\n")
    assert mj_ffi.check_cached(so) is None
    data = bytearray(so.read_bytes())
    data[500:503] = b"abc"  # three flipped bytes
    so.write_bytes(bytes(data))
    assert "SHA-256 differs" in mj_ffi.check_cached(so)
    so.write_bytes(bytes(data[:300]))  # truncated
    assert "SHA-256 differs" in mj_ffi.check_cached(so)


def test_a_cached_handler_without_a_record_is_loaded_in_a_child_first(tmp_path):
    from wfjax.envs import mj_ffi

    so = tmp_path / "mj_ffi-x.so"
    so.write_bytes(b"\x7fELF" + bytes(1000))  # an invalid library, no record (an earlier version's cache)
    why = mj_ffi.check_cached(so)
    assert why is not None and not (tmp_path / "mj_ffi-x.so.sha256").exists()


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncate", "flip"])
def test_a_damaged_cached_handler_is_rebuilt_with_one_line(damage, tmp_path_factory, tmp_path):
    """Build the handler once, damage the cached library (truncated, or three bytes flipped in its
    code), and load it again in a fresh process: one line says it is rebuilt, and it works."""
    import shutil
    import subprocess
    import sys

    from _shared import shared_once

    code = "from wfjax.envs import mj_ffi; print(mj_ffi.available())"

    def load(cache):
        env = dict(os.environ, PYTHONPATH=str(REPO), WFJAX_CACHE=str(cache), JAX_PLATFORMS="cpu")
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)

    built = shared_once(tmp_path_factory, "reliab-mj-ffi", lambda p: load(p))
    shutil.copytree(built, tmp_path / "cache", ignore=shutil.ignore_patterns("done"))
    so = next((tmp_path / "cache").glob("mj_ffi-*.so"))
    data = bytearray(so.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    else:
        mid = len(data) // 2
        data[mid:mid + 3] = bytes(b ^ 0xFF for b in data[mid:mid + 3])
    so.write_bytes(bytes(data))
    p = load(tmp_path / "cache")
    assert p.returncode == 0 and p.stdout.strip() == "True", p.stderr
    lines = [line for line in p.stderr.splitlines() if "wfjax:" in line]
    assert len(lines) == 1 and "damaged" in lines[0] and "rebuilding" in lines[0], p.stderr
    assert load(tmp_path / "cache").stderr.count("wfjax:") == 0  # sound now: loaded silently


# -- 6. a full disk, a read-only folder, a long name, a bad backend, a closed pipe: one line -------
def test_a_full_disk_during_a_checkpoint_save_is_one_line(tmp_path, capsys, monkeypatch):
    """orbax's save fails as TensorStore's does on a full disk (its threads log the error with a
    traceback, then it raises): one line, exit 2, the earlier checkpoint intact, no tmp folder."""
    import errno
    import logging

    import orbax.checkpoint as ocp

    from wfjax.io.checkpoint import saved_steps

    real = ocp.CheckpointManager.save

    def save(self, step, *args, **kwargs):
        if step == 2:
            (tmp_path / "r" / "checkpoints" / "2.orbax-checkpoint-tmp-1").mkdir()
            logging.getLogger("absl").error("_SignalingThread.run() raised an exception", exc_info=True)
            raise ValueError(f"RESOURCE_EXHAUSTED: Error writing in OCDBT database: Failed to write 8868 bytes: "
                             f"No space left on device [os_error_code='{errno.ENOSPC}']")
        return real(self, step, *args, **kwargs)

    monkeypatch.setattr(ocp.CheckpointManager, "save", save)
    assert train(tmp_path, "name=r", *EVERY) == 2
    err = one_line(capsys.readouterr().err)
    assert err == (f"error: cannot save checkpoint step 2 in {tmp_path / 'r' / 'checkpoints'}: No space left on "
                   "device; the checkpoints saved before are intact"), err
    assert saved_steps(tmp_path / "r") == [1]
    assert not list((tmp_path / "r" / "checkpoints").glob("*tmp*"))


def test_a_full_disk_writing_the_logs_is_one_line(tmp_path, capsys, monkeypatch):
    import errno

    from wfjax.io import runfiles

    real = runfiles.atomic_write

    def atomic_write(path, text):
        if path.name == "returns.csv":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path) + ".tmp")
        return real(path, text)

    monkeypatch.setattr(runfiles, "atomic_write", atomic_write)
    assert train(tmp_path, "name=r") == 2
    err = one_line(capsys.readouterr().err)
    assert err == (f"error: cannot write {tmp_path / 'r' / 'returns.csv.tmp'}: No space left on device; the "
                   "checkpoints saved before are intact"), err


@pytest.mark.slow
@pytest.mark.xdist_group("reliab-bf")  # evaluates the shared bf= run (see above)
def test_evaluate_into_a_read_only_run_folder_is_one_line(bf_run, capsys, monkeypatch):
    import errno

    from wfjax.cli import evaluate
    from wfjax.io import runfiles

    def atomic_write(path, text):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path) + ".tmp")

    monkeypatch.setattr(runfiles, "atomic_write", atomic_write)
    assert evaluate.main([f"run={bf_run / 'grid'}", "episodes=1", "pictures=false"]) == 2
    err = one_line(capsys.readouterr().err)
    assert err == f"error: cannot write {bf_run / 'grid' / 'evaluation.json.tmp'}: Read-only file system", err


def test_a_name_longer_than_a_folder_name_is_one_line(tmp_path, capsys):
    assert train(tmp_path, "name=" + "x" * 256) == 2
    assert one_line(capsys.readouterr().err) == "error: name= is 256 bytes long; a folder name holds at most 255 bytes"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("platforms", ["bogus", "cuda"])
def test_a_jax_platform_that_cannot_start_is_one_line(platforms, tmp_path):
    p = script("train.py", "seeds=2", "episodes=5", f"out={tmp_path}", env_extra={"JAX_PLATFORMS": platforms})
    _, err = p.communicate(timeout=300)
    assert p.returncode == 2 and one_line(err).startswith(f"error: JAX_PLATFORMS='{platforms}': the backend cannot "
                                                          "start ("), err
    assert list(tmp_path.iterdir()) == []


def test_a_closed_stdout_after_a_complete_run_is_no_traceback(tmp_path, capsys, monkeypatch):
    import sys

    from wfjax.io.safety import quiet_broken_pipe  # what wfjax-train and wfjax-evaluate run in

    class Gone:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Gone())
    assert quiet_broken_pipe(lambda: train(tmp_path, "name=r")) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert (tmp_path / "r" / "summary.json").is_file()


# -- 7. basis files float32 holds; a degenerate unit never hangs the map -------------------------
@pytest.mark.parametrize("value, what", [("1e-44", "float32 cannot hold"), ("1e40", "float32 cannot hold")])
def test_a_precision_float32_cannot_hold_is_one_line(value, what, bf_run, tmp_path):
    from wfjax.core import ngnet

    text = (bf_run / "grid" / "bf.dat").read_text()
    row = re.search(r"row 0 (\S+) ", text.split("invSigma", 1)[1]).group(1)  # unit 0's first diagonal entry
    bad = tmp_path / "bad.dat"
    bad.write_text(text.replace(f"row 0 {row} ", f"row 0 {value} ", 1))
    with pytest.raises(ValueError) as info:
        ngnet.load_dat(bad)
    msg = str(info.value)
    assert "unit 0" in msg and what in msg and str(bad) in msg and "\n" not in msg, msg


def test_a_degenerate_unit_is_clipped_on_the_map(capsys):
    from wfjax.io.plotting import MAP_REACH, unit_ellipses

    mu = np.array([[0.0, 0.0], [0.5, 0.5], [1e30, 0.0]])
    cov = np.array([np.eye(2) * 0.01, np.eye(2) * 1e44, np.eye(2) * 0.01])
    got = unit_ellipses(mu, cov, "map.png")
    assert len(got) == 2 and np.allclose(got[0][1:3], (0.2, 0.2))
    assert got[1][1] == got[1][2] == 2 * MAP_REACH
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "map.png: 1 basis unit(s) wider" in err and "1 with a centre off the map" in err


# -- 8. the small silent or misleading cases -------------------------------------------------------
@pytest.mark.parametrize("arg, want", [
    ("out=", "error: out= must not be empty (leave it unset for runs/)"),
    ("learner.alpha_min=0.9", "error: alpha_min must be <= alpha0 (the floor of its decay), got 0.9 > 0.7"),
    ("learner.tau_min=0.5", "error: tau_min must be <= tau0 (the floor of its decay), got 0.5 > 0.03"),
    ("hydra.run.dir=/x", "error: hydra.run.dir= does nothing here: wfjax composes its config with hydra's compose "
                         "API, without hydra's run folders or logging; use out= and name="),
    ("name=héllo", "error: 'name=héllo': hydra's override grammar does not take the character 'é' in an unquoted "
                   "value; quote it: name='héllo'"),
    ("out=~/x", "error: 'out=~/x': hydra's override grammar does not take the character '~' in an unquoted value; "
                "quote it: out='~/x'"),
    ("name=a;b", "error: 'name=a;b': hydra's override grammar does not take the character ';' in an unquoted "
                 "value; quote it: name='a;b'"),
])
def test_silent_or_misleading_overrides_are_one_line(arg, want, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # out= (empty) used to write to ./runs
    assert train_main(TINY + [arg]) == 2
    assert one_line(capsys.readouterr().err) == want
    assert list(tmp_path.iterdir()) == []


def test_quoted_odd_names_and_a_home_out_are_taken(tmp_path, monkeypatch):
    from wfjax.cli.train import compose, run_dir_for

    monkeypatch.setenv("HOME", str(tmp_path))
    assert run_dir_for(compose(["name='héllo~;'", "out='~/runs'"])) == tmp_path / "runs" / "héllo~;"


def test_a_folder_without_checkpoints_is_not_offered_to_resume(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.yaml").write_text("method: {name: wfdcob}\ntask: {name: nav}\n")  # killed compiling
    assert train(tmp_path, "name=r") == 2
    err = one_line(capsys.readouterr().err)
    assert "holds no checkpoint" in err and "resume=" not in err and "overwrite=true" in err, err


def test_the_lock_error_names_only_a_live_holder(tmp_path):
    import fcntl

    from wfjax.io.rundir import RunFolderError, RunLock

    (tmp_path / "r").mkdir()
    fd = os.open(tmp_path / "r" / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # held by this process through another descriptor ...
    os.write(fd, b"999999999\n")  # ... which left a stale pid in the file
    try:
        with pytest.raises(RunFolderError) as info:
            RunLock(tmp_path / "r").acquire()
        assert "in use by another run;" in str(info.value) and "pid" not in str(info.value)
    finally:
        os.close(fd)


@pytest.mark.parametrize("kind", ["device", "fifo", "binary"])
def test_a_bf_file_that_is_not_a_text_file_is_named_as_such(kind, tmp_path, capsys):
    if kind == "device":
        path = Path("/dev/zero")
    elif kind == "fifo":
        path = tmp_path / "pipe.dat"
        os.mkfifo(path)
    else:
        path = tmp_path / "bin.dat"
        path.write_bytes(b"\xff\xfe\x00garbage")
    assert train(tmp_path / "out", f"bf={path}") == 2
    err = one_line(capsys.readouterr().err)
    assert str(path) in err and ("not a regular file" in err if kind != "binary" else "not a text file" in err), err


def test_a_binary_config_yaml_on_resume_is_one_line(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.yaml").write_bytes(b"\xff\xfe\x00\x01binary")
    assert train_main([f"resume={tmp_path / 'r'}"]) == 2
    err = one_line(capsys.readouterr().err)
    assert str(tmp_path / "r" / "config.yaml") in err and "not a text file" in err, err


def test_two_default_named_runs_in_the_same_second_get_two_folders(tmp_path, monkeypatch):
    import time

    from wfjax.cli.train import compose, run_dir_for

    monkeypatch.setattr(time, "strftime", lambda fmt, *a: "20260101-000000")
    cfg = compose([f"out={tmp_path}"])
    first = run_dir_for(cfg)
    assert first == tmp_path / "nav-wfdcob-20260101-000000"
    first.mkdir()
    (first / "config.yaml").write_text("method: {name: wfdcob}\ntask: {name: nav}\n")
    assert run_dir_for(cfg) == tmp_path / "nav-wfdcob-20260101-000000-2"


def test_a_compiled_chunk_whose_peak_exceeds_the_free_memory_is_refused_before_running(tmp_path, capsys,
                                                                                       monkeypatch):
    """The carry fits (the check before compiling passes) but the chunk's peak, carry plus XLA's
    scratch as the compiled program plans it, does not: one line, before any chunk runs."""
    from wfjax.cli import run as run_mod
    from wfjax.train.memory import compiled_peak

    seen = {}
    real = compiled_peak

    def peak(compiled):
        seen["peak"] = real(compiled)
        return seen["peak"]

    monkeypatch.setattr("wfjax.train.memory.compiled_peak", peak)
    calls = []
    carry = {}

    def available(mesh):  # enough for the carry, not for the carry plus the scratch
        calls.append(1)
        return (carry["bytes"] + 1 if len(calls) > 1 else 2**40), "available host memory"

    orig_check = run_mod.Run.check_memory

    def check_memory(self):
        carry["bytes"] = self.carry_bytes()
        return orig_check(self)

    monkeypatch.setattr(run_mod.Run, "check_memory", check_memory)
    monkeypatch.setattr("wfjax.train.batch.available_memory", available)
    assert train(tmp_path, "name=r") == 2
    err = one_line(capsys.readouterr().err)
    assert "basis units do not fit: the compiled chunk needs about" in err, err
    assert seen["peak"] > carry["bytes"]  # the scratch is more than nothing
    assert not (tmp_path / "r" / "returns.csv").exists() and not (tmp_path / "r" / "checkpoints" / "1").exists()


def test_a_generated_basis_set_is_read_back_from_the_run_not_generated_again(tmp_path, monkeypatch):
    """A generated basis set (the maze's grid, the MuJoCo tasks' repulsion-packed bubbles) may come
    out with other last bits on another machine; resume and evaluation use the set the run folder
    recorded (bf.dat), so a run moved between machines evaluates and resumes as it trained."""
    import numpy as np

    import wfjax
    from wfjax.core import ngnet

    wfjax.train(seeds=2, episodes=6, chunk=3, out=str(tmp_path), name="g", progress=False)
    run = tmp_path / "g"
    before = wfjax.evaluate(run, write=False, episodes=2)
    grid = ngnet.grid_set

    def elsewhere(*a, **k):  # this "machine" generates the grid one ulp off
        net = grid(*a, **k)
        return net._replace(mu=np.nextafter(np.asarray(net.mu, np.float32), np.float32(np.inf)))

    monkeypatch.setattr(ngnet, "grid_set", elsewhere)
    after = wfjax.evaluate(run, write=False, episodes=2)
    assert after["policies"] == before["policies"]
    res = wfjax.train(resume=str(run), episodes=8, progress=False)  # resume, extended, on the recorded set
    assert res.returns.shape == (8, 2) and np.isfinite(res.returns).all()
