"""Helpers shared by the test modules that train: one build per test session across pytest-xdist
workers, and one persistent JAX compilation cache for all of them."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import jax
import pytest


def shared_root(factory) -> Path:
    """The temporary root common to every xdist worker of this session."""
    root = factory.getbasetemp()
    return root.parent if os.environ.get("PYTEST_XDIST_WORKER") else root


def shared_once(factory, name: str, build) -> Path:
    """``build(path)`` once per session, whichever worker comes first (a file lock); returns path."""
    import fcntl

    root = shared_root(factory)
    path = root / name
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (path / "done").exists():
            shutil.rmtree(path, ignore_errors=True)
            path.mkdir(parents=True)
            build(path)
            (path / "done").write_text("ok")
    return path


@pytest.fixture(scope="module", autouse=True)
def xla_cache(tmp_path_factory):
    """One persistent compilation cache for the session, used by every test module (conftest imports
    it) and every xdist worker: a computation that several tests compile, e.g. the same training chunk
    or MJX step, compiles once. Tests that start subprocesses pass its path on."""
    from jax.experimental.compilation_cache import compilation_cache as cc

    path = shared_root(tmp_path_factory) / "wfjax-xla-cache"
    new = {"jax_compilation_cache_dir": str(path), "jax_persistent_cache_min_compile_time_secs": 0,
           "jax_persistent_cache_min_entry_size_bytes": 0}
    old = {n: getattr(jax.config, n) for n in new}
    for n, v in new.items():
        jax.config.update(n, v)
    cc.reset_cache()  # the cache binds its folder once: re-bind it to this one
    yield path
    for n, v in old.items():
        jax.config.update(n, v)
    cc.reset_cache()


# -- the bad-input tests' small training command and their one-line check -----------------------------
TINY = ["seeds=2", "episodes=5", "chunk=50", "progress=false"]


def one_line(err: str) -> str:
    """The one ``error: ...`` line of ``err`` (no traceback), or an assertion error."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def train(out: Path, *args) -> int:
    """The training command with :data:`TINY` into ``out``."""
    from wfjax.cli.train import train_main

    return train_main(TINY + [f"out={out}", *args])
