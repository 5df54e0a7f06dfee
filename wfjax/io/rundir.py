"""Run folders that cannot be clobbered: a valid name, no reuse without ``overwrite=true``, and an
exclusive lock for the lifetime of the process that trains into it.

``name=`` is one path component (not empty, no ``/``, not ``.`` or ``..``), so a run never lands in
``out/`` itself or outside it. An existing, non-empty run folder is refused (continue it with
``resume=`` or pick another name) unless ``overwrite=true``, which clears it once the lock is held,
and only where it is a wfjax run folder (its ``config.yaml`` is a run's config) and not a symbolic
link (which could point out of ``out=``: :func:`refuse_overwrite`).
The lock is ``fcntl.flock`` on ``<run dir>/.lock`` (released by the kernel when the process ends,
``kill -9`` included); the file holds the holder's pid, which a second run names in its error.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .checkpoint import CheckpointError

LOCK_FILE = ".lock"


class RunFolderError(CheckpointError):
    """A run folder cannot be used: taken, locked by another process or not writable (one line)."""


def check_name(name) -> str:
    """``name`` as a single path component; else a one-line ValueError."""
    text = str(name)
    if not text.strip():
        raise ValueError("name= must not be empty (leave it unset for <task>-<method>-<timestamp>)")
    if "/" in text or os.sep in text or "\0" in text or text in (".", ".."):
        raise ValueError(f"name={text!r} must be one folder name inside out= (no '/', not '.' or '..')")
    if len(text.encode(errors="surrogateescape")) > NAME_MAX:
        raise ValueError(f"name= is {len(text.encode(errors='surrogateescape'))} bytes long; a folder name holds at "
                         f"most {NAME_MAX} bytes")
    return text


NAME_MAX = 255  # bytes in one path component (Linux, macOS)


def os_error(e: OSError) -> str:
    """The cause of an OSError in a few words (its strerror)."""
    return e.strerror or type(e).__name__


def is_taken(run_dir: Path) -> bool:
    """A run folder exists and holds something other than a stale lock file."""
    run_dir = Path(run_dir)
    return run_dir.is_dir() and any(p.name != LOCK_FILE for p in run_dir.iterdir())


def is_run_folder(run_dir: Path) -> bool:
    """``run_dir`` holds a ``config.yaml`` that is a wfjax run's config (a mapping with method and task)."""
    import yaml

    try:
        cfg = yaml.safe_load((Path(run_dir) / "config.yaml").read_bytes())
    except (OSError, ValueError, yaml.YAMLError):
        return False
    return isinstance(cfg, dict) and "method" in cfg and "task" in cfg


def refuse_overwrite(run_dir: Path) -> None:
    """One-line RunFolderError where ``overwrite=true`` must not clear ``run_dir``: a symbolic link
    (its target may lie anywhere), or a non-empty folder that is not a wfjax run folder (a mistyped
    ``name=`` next to ``overwrite=true`` must not delete someone's files)."""
    run_dir = Path(run_dir)
    if run_dir.is_symlink():
        raise RunFolderError(f"overwrite=true: {run_dir} is a symbolic link (to {os.readlink(run_dir)}); overwrite "
                             "clears only a run folder inside out=, never a link's target: remove the link or pick "
                             "another name=")
    if is_taken(run_dir) and not is_run_folder(run_dir):
        raise RunFolderError(f"overwrite=true: {run_dir} is not a wfjax run folder (no config.yaml of a run); "
                             "nothing was removed: pick another name= or out=")


def refuse_existing(run_dir: Path) -> None:
    """One-line RunFolderError for an existing run folder (``overwrite=false``)."""
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise RunFolderError(f"{run_dir} exists and is not a folder; pick another name= or out=")
    if is_taken(run_dir):
        from .checkpoint import saved_steps

        if not saved_steps(run_dir):
            raise RunFolderError(f"run folder {run_dir} already exists and holds no checkpoint (a run stopped before "
                                 "its first save, or trained with checkpoint.enabled=false), so it cannot resume: "
                                 "pick another name=, or pass overwrite=true to replace it")
        raise RunFolderError(f"run folder {run_dir} already exists; continue it with resume={run_dir}, "
                             "pick another name=, or pass overwrite=true to replace it")


class RunLock:
    """Exclusive ``flock`` on ``<run dir>/.lock`` (creates the folder); ``release`` or process exit
    frees it. ``held_elsewhere``: another process of the same multi-process run holds it (process
    0, which writes the folder): acquire and release do nothing."""

    def __init__(self, run_dir: Path, held_elsewhere: bool = False):
        self.dir = Path(run_dir)
        self.path = self.dir / LOCK_FILE
        self.fd: int | None = None
        self.held_elsewhere = held_elsewhere

    def acquire(self) -> "RunLock":
        import fcntl

        if self.fd is not None or self.held_elsewhere:
            return self
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunFolderError(f"cannot write the run folder {self.dir}: {os_error(e)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 64).decode(errors="replace").strip()
            os.close(fd)
            who = f" (pid {holder})" if _alive(holder) else ""  # the holder may not have written its pid yet
            raise RunFolderError(f"run folder {self.dir} is in use by another run{who}; wait for it "
                                 "to finish or pick another name=") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = None


def _alive(pid: str) -> bool:
    """``pid`` (text) names a live process."""
    if not pid.isdigit() or int(pid) > 2**22:
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:  # alive, another user's
        return True
    return True


def clear(run_dir: Path) -> None:
    """Remove everything in a run folder except the lock file (``overwrite=true``, lock held)."""
    for p in Path(run_dir).iterdir():
        if p.name == LOCK_FILE:
            continue
        try:
            shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        except OSError as e:
            raise RunFolderError(f"overwrite=true: cannot remove {p}: {os_error(e)}") from None
