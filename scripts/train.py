#!/usr/bin/env python
"""``python scripts/train.py ...`` = ``wfjax-train ...`` (see wfjax/cli/commands.py; ``--help`` for usage)."""
import sys

from wfjax.cli.commands import train

if __name__ == "__main__":
    sys.exit(train())
