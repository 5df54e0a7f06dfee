#!/usr/bin/env python
"""``python scripts/plot.py ...`` = ``wfjax-plot ...`` (see wfjax/cli/commands.py; ``--help`` for usage)."""
import sys

from wfjax.cli.commands import plot

if __name__ == "__main__":
    sys.exit(plot())
