#!/usr/bin/env python
"""Train DCOB / WF-DCOB / wire-fitting learners: ``python scripts/train.py method=wfdcob task=nav``.

Overrides are hydra-style ``key=value`` (see configs/). Writes a run folder under ``out`` (runs/).
"""
import sys

from wfjax.cli import train_main

if __name__ == "__main__":
    sys.exit(train_main())
