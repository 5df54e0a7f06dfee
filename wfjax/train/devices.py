"""Process-level device setup that must happen before JAX starts (no JAX import here).

``cpu_devices=N`` on the command line splits the host CPU into N XLA devices, and the learner axis
is sharded over them, so every core trains its own block of learners. The training command's
default is ``auto``, the number of cores this process may run on. Results are the same for any
device count up to float32 rounding: the per-device batch shape changes how XLA vectorises
reductions, and learning dynamics can amplify that over hundreds of episodes. So a run is bitwise
reproducible for a given device count, which its ``config.yaml`` records (``cpu_devices: N``).
``cpu_devices=1`` is the one-device run on any machine. A resumed or evaluated run gets the count
it was trained with by default; ``resume=DIR cpu_devices=N`` continues on N devices (the restore
re-pads the checkpoint's batch, padded to a multiple of the old count, to the new one).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from ..envs import usable_cores  # the envs package itself imports nothing heavy

DEFAULT = "auto"  # the training command's cpu_devices (the schema's and config.yaml's default too)
_FLAG = "--xla_force_host_platform_device_count"


def _given(argv: list[str], key: str) -> str | None:
    """The value of the last ``key=value`` among the overrides (None when absent)."""
    values = [a.split("=", 1)[1] for a in argv if a.startswith(key + "=")]
    return values[-1] if values else None


def recorded_cpu_devices(run_dir: str) -> str | None:
    """``cpu_devices`` of a run folder's ``config.yaml`` (None when absent, null or unreadable: the
    commands then report the folder's problem themselves)."""
    import yaml

    try:
        value = yaml.safe_load((Path(run_dir) / "config.yaml").read_text()).get("cpu_devices")
    except (OSError, AttributeError, yaml.YAMLError):
        return None
    return None if value is None else str(value)


def _flag_count() -> int | None:
    m = re.search(_FLAG + r"=(\d+)", os.environ.get("XLA_FLAGS", ""))
    return int(m.group(1)) if m else None


def configure_from_argv(argv: list[str], default: str | None = DEFAULT, run_key: str = "resume",
                        processes: int = 1) -> int | None:
    """Set XLA's CPU device count before JAX is imported and return it (None: XLA's own single device).

    The count comes from ``cpu_devices=N|auto|null`` among the overrides, else from the
    ``config.yaml`` of the run folder named by ``run_key=`` (the count the run was trained with,
    split evenly over ``processes``: a run records all of its processes' devices), else from
    ``default``; ``auto`` is :func:`~wfjax.envs.usable_cores`, ``null`` leaves ``XLA_FLAGS`` as it is.
    A count already in ``XLA_FLAGS`` wins over ``default``, not over the other two. Any other value
    is a one-line error (exit 2)."""
    value = _given(argv, "cpu_devices")
    if value is None and _given(argv, run_key) is not None:
        value = recorded_cpu_devices(_given(argv, run_key)) or "null"
        if processes > 1 and value.isdigit():
            if int(value) % processes:
                print(f"error: the run trained on {value} CPU devices, which do not split evenly over {processes} "
                      "processes; give cpu_devices= (per process)", file=sys.stderr)
                raise SystemExit(2)
            value = str(int(value) // processes)
    if value is None:
        if default is None or _flag_count() is not None:
            return _flag_count()
        value = default
    if value in ("null", "None", ""):
        return _flag_count()
    if value == "auto":
        value = str(usable_cores())
    if not value.isdigit() or int(value) < 1:
        print(f"error: cpu_devices must be a positive integer or auto, got {value!r}", file=sys.stderr)
        raise SystemExit(2)
    flags = re.sub(_FLAG + r"=\d+", "", os.environ.get("XLA_FLAGS", ""))
    os.environ["XLA_FLAGS"] = f"{flags} {_FLAG}={value}".strip()
    return int(value)


def distributed_from_argv(argv: list[str]):
    """The ``distributed.*`` overrides as a :class:`~wfjax.core.schema.DistributedConfig` (a bad
    value is a one-line error, exit 2), read before JAX starts."""
    import yaml

    from ..core.schema import ConfigError, DistributedConfig

    given = {k: _given(argv, f"distributed.{k}") for k in DistributedConfig.keys()}
    try:
        return DistributedConfig(**{k: None if v is None else yaml.safe_load(v) for k, v in given.items()})
    except (ConfigError, yaml.YAMLError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def join_processes(cfg) -> None:
    """Join the processes of a multi-process run (``cfg``: a DistributedConfig; nothing to do
    without a coordinator), before anything starts JAX's backend. On the CPU the processes'
    collectives go over gloo."""
    if not cfg.enabled:
        return
    import jax

    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=cfg.coordinator, num_processes=cfg.processes,
                               process_id=cfg.process_id)


def configure_compile_cache() -> None:
    """Default JAX's persistent compilation cache to ``$XDG_CACHE_HOME/wfjax/xla`` (``~/.cache``),
    every compilation included, so that a second run with the same shapes skips XLA compilation
    (the cached executable is the one XLA would build: results are unchanged). An explicit
    ``JAX_COMPILATION_CACHE_DIR`` wins; set it empty to switch the cache off."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(root, "wfjax", "xla"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    problem = cache_dir_problem(os.environ["JAX_COMPILATION_CACHE_DIR"])
    if problem:  # a cache below a file, on a read-only disk, ...: one line, then compile without it
        print(f"warning: the compilation cache {os.environ['JAX_COMPILATION_CACHE_DIR']} cannot be used "
              f"({problem}); compiling without it", file=sys.stderr)
        os.environ["JAX_COMPILATION_CACHE_DIR"] = ""


def cache_dir_problem(path: str) -> str | None:
    """None where ``path`` (empty: the cache is off) is a folder this process can create and write
    in, else the OS's reason."""
    if not path:
        return None
    try:
        os.makedirs(path, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            return "Permission denied"
    except OSError as e:
        return e.strerror or type(e).__name__
    return None


def program_cache_dir() -> str | None:
    """Where the training command keeps the chunks' exported programs (:mod:`wfjax.train.programs`):
    beside JAX's persistent compilation cache, ``<its folder>-programs``; None where that cache is
    switched off (``JAX_COMPILATION_CACHE_DIR`` empty or unset)."""
    d = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    return f"{d.rstrip(os.sep)}-programs" if d else None
