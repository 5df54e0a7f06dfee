#!/usr/bin/env python
"""``python scripts/evaluate.py ...`` = ``wfjax-evaluate ...`` (see wfjax/commands.py; ``--help`` for usage)."""
import sys

from wfjax.commands import evaluate

if __name__ == "__main__":
    sys.exit(evaluate())
