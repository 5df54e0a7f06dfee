#!/usr/bin/env python
"""``python scripts/evaluate.py ...`` = ``wfjax-evaluate ...`` (see wfjax/cli/commands.py; ``--help`` for usage)."""
import sys

from wfjax.cli.commands import evaluate

if __name__ == "__main__":
    sys.exit(evaluate())
