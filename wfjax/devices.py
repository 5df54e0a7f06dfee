"""Process-level device setup that must happen before JAX starts (no JAX import here).

``cpu_devices=N`` on the command line splits the host CPU into N XLA devices (the learner axis is
then sharded over them, e.g. both cores of a 2-core machine). Results are the same as with one
device up to float32 rounding (the per-device batch shape changes how XLA vectorises reductions),
which learning dynamics can amplify over hundreds of episodes; the default (1 device) is bitwise
reproducible.
"""

from __future__ import annotations

import os
import re


def configure_from_argv(argv: list[str]) -> None:
    """Apply ``cpu_devices=N`` from the overrides to XLA_FLAGS (before JAX is imported)."""
    for arg in argv:
        if arg.startswith("cpu_devices="):
            value = arg.split("=", 1)[1]
            if value in ("null", "None", ""):
                return
            if not value.isdigit() or int(value) < 1:
                import sys

                print(f"error: cpu_devices must be a positive integer, got {value!r}", file=sys.stderr)
                raise SystemExit(2)
            flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", os.environ.get("XLA_FLAGS", ""))
            os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={value}".strip()
