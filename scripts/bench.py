#!/usr/bin/env python
"""``python scripts/bench.py ...`` = ``wfjax-bench ...`` (see wfjax/commands.py; ``--help`` for usage)."""
import sys

from wfjax.commands import bench

if __name__ == "__main__":
    sys.exit(bench())
