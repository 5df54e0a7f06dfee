"""Command-line entry points (``scripts/train.py``): hydra-style ``key=value`` overrides composed
with hydra's compose API over ``configs/``; every configuration error is one line, before any
compilation."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from . import config as config_mod


def parse_overrides(argv: list[str]) -> list[str]:
    """Check the shape of the overrides and the group choices (method=, task=) up front."""
    for arg in argv:
        if "=" not in arg or arg.startswith("="):
            raise config_mod.ConfigError(f"arguments must be key=value overrides, got {arg!r}")
        key, value = arg.split("=", 1)
        key = key.lstrip("+~")
        if key in ("method", "task"):
            options = config_mod.choices(key)
            if value not in options:
                raise config_mod.ConfigError(f"unknown {key} {value!r}; choose one of {', '.join(options)}")
    return list(argv)


def compose(argv: list[str]) -> dict:
    """Compose configs/config.yaml with the overrides into a plain dict."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    overrides = parse_overrides(argv)
    try:
        with initialize_config_dir(config_dir=str(config_mod.CONFIG_DIR), version_base="1.3"):
            cfg = hydra_compose(config_name="config", overrides=overrides)
    except (HydraException, OmegaConfBaseException) as e:
        first = str(e).strip().splitlines()[0]
        raise config_mod.ConfigError(f"bad override: {first}") from None
    return OmegaConf.to_container(cfg, resolve=True)


def run_dir_for(cfg: dict) -> Path:
    name = cfg.get("name") or f"{cfg['task']['name']}-{cfg['method']['name']}-{time.strftime('%Y%m%d-%H%M%S')}"
    return Path(cfg.get("out") or "runs") / name


def train_main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cfg = compose(argv)
        from .run import NonFiniteError, Run

        run = Run(cfg, run_dir_for(cfg))
    except (config_mod.ConfigError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        summary = run.train(progress=bool(cfg.get("progress", True)))
    except NonFiniteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    print(f"run folder: {run.dir}")
    print(f"final mean return {summary['final_mean_return']:.4f} (last {summary['final_window']} episodes), "
          f"learners ever reaching the goal {summary['fraction_learners_ever_success']:.2f}, "
          f"compile {summary['compile_s']:.1f} s, train {summary['train_wall_s']:.1f} s, "
          f"{summary['env_steps_per_s']:.3g} env steps/s")
    return 0
