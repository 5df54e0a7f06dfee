"""Command-line entry points (``scripts/train.py``): hydra-style ``key=value`` overrides composed
with hydra's compose API over ``configs/``; every configuration error is one line, before any
compilation."""

from __future__ import annotations

import re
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
        m = re.match(r"Could not override '([^']+)'", first)
        if m:
            raise config_mod.ConfigError(unknown_key_message(m.group(1), overrides)) from None
        raise config_mod.ConfigError(f"bad override: {first}") from None
    return OmegaConf.to_container(cfg, resolve=True)


def unknown_key_message(key: str, overrides: list[str]) -> str:
    """'unknown option' with the keys that are valid at that level (for the chosen method/task)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    groups = [o for o in overrides if o.split("=", 1)[0] in ("method", "task")]
    with initialize_config_dir(config_dir=str(config_mod.CONFIG_DIR), version_base="1.3"):
        node = OmegaConf.to_container(hydra_compose(config_name="config", overrides=groups))
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.get(p) if isinstance(node, dict) else None
        if node is None:
            break
    where = ".".join(parts[:-1])
    if not isinstance(node, dict):
        return f"unknown option {key!r}"
    label = f"{where} ({node['name']})" if isinstance(node.get("name"), str) and where in ("method", "task") else (where or "top level")
    return f"unknown option {key!r}; valid keys at {label}: {', '.join(sorted(node))}"


def run_dir_for(cfg: dict) -> Path:
    name = cfg.get("name")
    name = f"{cfg['task']['name']}-{cfg['method']['name']}-{time.strftime('%Y%m%d-%H%M%S')}" if name is None else str(name)
    return Path(str(cfg.get("out") or "runs")) / name


RESUME_FREE = ("progress", "checkpoint", "resume", "time_limit_s", "cpu_devices", "physics_threads")  # the only overrides that may change on resume


def _override_key(arg: str) -> str:
    return arg.split("=", 1)[0].lstrip("+~")


def resume_run(argv: list[str], resume_dir: str):
    """(Run, cfg) continuing ``resume_dir``: the config comes from its ``config.yaml``; ``cfg`` holds
    the progress / checkpoint settings (defaults + the given overrides). Any other override must
    resolve to the run's own config, else a one-line ConfigError."""
    from .checkpoint import config_diff, normalize
    from .run import Run

    run = Run.from_dir(resume_dir)
    free = [a for a in argv if _override_key(a).split(".")[0] in ("progress", "checkpoint")]
    other = [a for a in argv if _override_key(a).split(".")[0] not in RESUME_FREE]
    cfg = compose(free)
    if other:
        given = compose(other + free)
        if any(_override_key(a) in ("name", "out") for a in other) and \
                run_dir_for(given).resolve() != Path(resume_dir).resolve():
            raise config_mod.ConfigError(f"resume={resume_dir}: out/name point at {run_dir_for(given)}, "
                                         "not at the run being resumed")
        diff = config_diff(normalize(run.resolved), normalize(config_mod.build(given)[4]))
        named = {_override_key(a) for a in other}
        diff.sort(key=lambda d: not any(d.startswith(k + ":") or d.startswith(k + ".") for k in named))
        if diff:
            raise config_mod.ConfigError(
                f"resume={resume_dir}: the override differs from the run's config.yaml ({diff[0]}, run vs given); "
                f"only progress= and checkpoint.* may change on resume")
    return run, cfg


def train_main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    from .checkpoint import CheckpointError, TrainingInterrupted
    from .checkpoint import settings as checkpoint_settings

    resume = next((a.split("=", 1)[1] for a in argv if "=" in a and _override_key(a) == "resume"), None)
    resume = None if resume in (None, "", "null", "None") else resume
    try:
        from .run import NonFiniteError, Run

        if resume is not None:
            run, cfg = resume_run(argv, resume)
        else:
            cfg = compose(argv)
            run = Run(cfg, run_dir_for(cfg))
        ckpt = checkpoint_settings(cfg.get("checkpoint"))
    except (config_mod.ConfigError, CheckpointError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        limit = cfg.get("time_limit_s")
        summary = run.train(progress=bool(cfg.get("progress", True)), checkpoint=ckpt, resume=resume is not None,
                            time_limit=None if limit is None else float(limit))
    except NonFiniteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except TrainingInterrupted as e:
        print(str(e), file=sys.stderr)
        return 130
    except KeyboardInterrupt:  # outside the chunk loop (compilation, final logs and figures)
        print(f"interrupted; checkpoints (if any) are in {run.dir / 'checkpoints'}; "
              f"python scripts/train.py resume={run.dir} continues or rewrites the logs", file=sys.stderr)
        return 130
    print(f"run folder: {run.dir}")
    goal = (f"learners ever reaching the goal {summary['fraction_learners_ever_success']:.2f}, "
            if run.env.name == "nav" else "")  # the humanoid tasks have no goal state
    print(f"final mean return {summary['final_mean_return']:.4f} (last {summary['final_window']} episodes), "
          f"{goal}compile {summary['compile_s']:.1f} s, train {summary['train_wall_s']:.1f} s, "
          f"{summary['env_steps_per_s']:.3g} env steps/s")
    return 0
