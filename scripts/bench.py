#!/usr/bin/env python
"""``python scripts/bench.py ...`` = ``python -m benchmarks.bench ...`` from the checkout root, run from any
directory of a checkout (``--help`` for usage). The benchmarks are not installed with the package."""
import sys
from pathlib import Path

if __name__ == "__main__":
    sys.path[0] = str(Path(__file__).resolve().parents[1])  # the checkout root in place of scripts/, as -m would
    from benchmarks.bench import main

    sys.exit(main())
