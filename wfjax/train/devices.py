"""Process-level device setup that must happen before JAX starts (no JAX import here).

``cpu_devices=N`` on the command line splits the host CPU into N XLA devices (the learner axis is
then sharded over them, e.g. both cores of a 2-core machine). Results are the same as with one
device up to float32 rounding (the per-device batch shape changes how XLA vectorises reductions),
which learning dynamics can amplify over hundreds of episodes; the default (1 device) is bitwise
reproducible. ``cpu_devices=auto`` takes the number of cores this process may run on (results are
then deterministic for a given core count, but differ between machines with different counts).
"""

from __future__ import annotations

import os
import re


def core_count() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # no sched_getaffinity (macOS)
        return os.cpu_count() or 1


def configure_from_argv(argv: list[str]) -> None:
    """Apply ``cpu_devices=N`` (or ``auto``: :func:`core_count`) from the overrides to XLA_FLAGS
    (before JAX is imported)."""
    for arg in argv:
        if arg.startswith("cpu_devices="):
            value = arg.split("=", 1)[1]
            if value in ("null", "None", ""):
                return
            if value == "auto":
                value = str(core_count())
            if not value.isdigit() or int(value) < 1:
                import sys

                print(f"error: cpu_devices must be a positive integer or auto, got {value!r}", file=sys.stderr)
                raise SystemExit(2)
            flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", os.environ.get("XLA_FLAGS", ""))
            os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={value}".strip()


def configure_compile_cache() -> None:
    """Default JAX's persistent compilation cache to ``$XDG_CACHE_HOME/wfjax/xla`` (``~/.cache``),
    every compilation included, so that a second run with the same shapes skips XLA compilation
    (the cached executable is the one XLA would build: results are unchanged). An explicit
    ``JAX_COMPILATION_CACHE_DIR`` wins; set it empty to switch the cache off."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(root, "wfjax", "xla"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
