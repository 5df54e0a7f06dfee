"""Shared fixtures for the wfjax tests (kept minimal)."""

from pathlib import Path

import pytest
from _shared import xla_cache  # noqa: F401  (autouse: every module shares the session's compilation cache)


@pytest.fixture
def shared_data() -> Path:
    """The project's shared data folder (``../shared/data`` next to the repository); skips when absent."""
    path = Path(__file__).parents[1].parent / "shared" / "data"
    if not path.is_dir():
        pytest.skip(f"shared data folder not found: {path}")
    return path
