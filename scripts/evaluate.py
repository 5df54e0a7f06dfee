#!/usr/bin/env python
"""Evaluate a run's checkpoint: ``python scripts/evaluate.py run=<run dir> [step=<chunk>|latest]
[episodes=10] [boltzmann=true] [video=<learner>]`` (see wfjax/evaluate.py)."""
import sys

from wfjax.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
