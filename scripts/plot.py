#!/usr/bin/env python
"""``python scripts/plot.py ...`` = ``wfjax-plot ...`` (see wfjax/commands.py; ``--help`` for usage)."""
import sys

from wfjax.commands import plot

if __name__ == "__main__":
    sys.exit(plot())
