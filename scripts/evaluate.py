#!/usr/bin/env python
"""Evaluate a run's checkpoint: ``python scripts/evaluate.py run=<run dir> [step=<chunk>|latest]
[episodes=10] [boltzmann=true] [video=<learner>]`` (see wfjax/evaluate.py)."""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering (wfjax/render.py)

from wfjax.evaluate import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
