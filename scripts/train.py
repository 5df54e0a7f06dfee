#!/usr/bin/env python
"""Train DCOB / WF-DCOB / wire-fitting learners: ``python scripts/train.py method=wfdcob task=nav``.

Overrides are hydra-style ``key=value`` (see configs/). Writes a run folder under ``out`` (runs/).
"""
import sys

from wfjax.devices import configure_from_argv

configure_from_argv(sys.argv[1:])  # cpu_devices=N must reach XLA before JAX starts

from wfjax.cli import train_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(train_main())
