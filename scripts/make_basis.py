#!/usr/bin/env python
"""``python scripts/make_basis.py ...`` = ``wfjax-make-basis ...`` (see wfjax/cli/commands.py; ``--help`` for usage)."""
import sys

from wfjax.cli.commands import make_basis

if __name__ == "__main__":
    sys.exit(make_basis())
