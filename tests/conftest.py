"""Shared fixtures for the wfjax tests (kept minimal)."""

from pathlib import Path

import pytest
from _shared import xla_cache  # noqa: F401  (requested below and by tests that pass it to subprocesses)


@pytest.fixture(scope="module", autouse=True)
def _session_compilation_cache(xla_cache):  # noqa: F811
    """Every test module shares the session's persistent compilation cache: a computation that several
    tests (or xdist workers) compile, e.g. the same training chunk or MJX step, compiles once."""
    yield xla_cache


@pytest.fixture
def shared_data() -> Path:
    """The project's shared data folder (``../shared/data`` next to the repository); skips when absent."""
    path = Path(__file__).parents[1].parent / "shared" / "data"
    if not path.is_dir():
        pytest.skip(f"shared data folder not found: {path}")
    return path
