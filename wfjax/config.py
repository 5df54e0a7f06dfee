"""From a composed config (``configs/``) to validated objects: env, action set, learner and loop.

Precedence for every method/learner value: the command line / method file when not null, else the
task's ``per_method`` default, else the task's ``learner`` default. All checks run before anything
is compiled, and every error is one line naming the value and what is allowed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import jax
import numpy as np

from . import ngnet
from .action_sets import DCOB, WFDCOB, WireFitting
from .learner import LearnerConfig
from .training import LoopConfig

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
METHODS = ("dcob", "wfdcob", "wf")
TASKS = ("nav", "crawl", "jump")


class ConfigError(ValueError):
    """A configuration value is invalid (the message is one line)."""


def choices(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


def _pick(key: str, *sources: dict, default: Any = None):
    for src in sources:
        if src is not None and src.get(key) is not None:
            return src[key]
    return default


def _float(v) -> float:
    return float(v) if not isinstance(v, str) else float(v.replace(".inf", "inf"))


def make_env(task: dict):
    name = task["name"]
    kwargs = dict(task.get("env") or {})
    if name == "nav":
        from .envs.nav import Navigation

        return Navigation(**kwargs)
    if name in ("crawl", "jump"):
        from .envs.humanoid import Humanoid

        return Humanoid(task=name, **kwargs)
    raise ConfigError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")


def cd_matrix(env) -> np.ndarray:
    """Ĉ_d such that C_d(x) = Ĉ_d x (C_d is linear for every task)."""
    return np.asarray(jax.jacobian(env.cd)(np.zeros(env.obs_dim, np.float32)), np.float32)


def make_basis(task: dict, bf_override, root: Path | None = None) -> tuple[ngnet.NGnet, dict]:
    """The task's basis-function set (or a .dat file) and a description of where it came from."""
    if bf_override:
        path = Path(bf_override)
        if not path.is_absolute() and root is not None and not path.exists():
            path = root / path
        return ngnet.load_dat(path), {"kind": "file", "path": str(path)}
    spec = dict(task["bf"])
    kind = spec.pop("kind")
    if kind == "grid":
        seed = int(spec.pop("seed", 0))
        return ngnet.grid_set(jax.random.PRNGKey(seed), **spec), {"kind": "grid", "seed": seed, **spec}
    if kind == "file":
        path = Path(spec["path"])
        if not path.is_absolute():
            path = Path(__file__).resolve().parent / "data" / path
        return ngnet.load_dat(path), {"kind": "file", "path": str(path)}
    raise ConfigError(f"unknown basis-function kind {kind!r}; choose grid or file")


def build(cfg: dict):
    """Validate a resolved config (plain dict) and build (env, action set, LearnerConfig, LoopConfig,
    resolved) where ``resolved`` is the config with every default filled in."""
    method, task = dict(cfg["method"]), dict(cfg["task"])
    mname = method.get("name")
    if mname not in METHODS:
        raise ConfigError(f"unknown method {mname!r}; choose one of {', '.join(METHODS)}")
    per = dict((task.get("per_method") or {}).get(mname) or {})
    tl = dict(task.get("learner") or {})
    cl = dict(cfg.get("learner") or {})

    seeds = int(cfg["seeds"])
    if seeds < 1:
        raise ConfigError(f"seeds must be >= 1, got {seeds}")
    episodes = int(_pick("episodes", cfg, task))
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    chunk = int(_pick("chunk", cfg, task, default=500))
    if chunk < 1:
        raise ConfigError(f"chunk must be >= 1, got {chunk}")

    lkeys = ("gamma", "lam", "alpha0", "alpha_decay", "alpha_min", "tau0", "tau_decay", "tau_min")
    lvals = {k: _pick(k, cl, per, tl) for k in lkeys}
    missing = [k for k, v in lvals.items() if v is None]
    if missing:
        raise ConfigError(f"learner values missing for {mname} on {task['name']}: {', '.join(missing)}")
    lcfg = LearnerConfig(**{k: float(v) for k, v in lvals.items()},
                         grad_clip=_float(method.get("grad_clip", math.inf)),
                         trace_max=_float(method.get("trace_max", math.inf)))
    try:
        lcfg.validate()
    except ValueError as e:
        raise ConfigError(str(e)) from None

    lp = dict(cfg.get("loop") or {})
    loop = LoopConfig(episodes=episodes, sync_actions=bool(_pick("sync_actions", lp, task, default=True)),
                      finish_action=bool(lp.get("finish_action", False)),
                      bootstrap_terminal=bool(lp.get("bootstrap_terminal", False)),
                      select_before_update=bool(lp.get("select_before_update", False)),
                      decide_fraction=float(lp.get("decide_fraction", 0.25)))
    if not 0 < loop.decide_fraction <= 1:
        raise ConfigError(f"loop.decide_fraction must be in (0, 1], got {loop.decide_fraction}")

    env = make_env(task)
    net, bf_info = make_basis(task, cfg.get("bf"))
    if net.dim != env.obs_dim:
        raise ConfigError(f"basis functions have dimension {net.dim} but the {task['name']} state has {env.obs_dim}")
    geo = dict(net=net, cp_matrix=np.asarray(env.cp_matrix, np.float32), cd_matrix=cd_matrix(env),
               dt=float(env.control_dt), max_action_steps=int(round(5.0 / env.control_dt)))
    resolved_method: dict[str, Any] = {"name": mname}
    if mname in ("dcob", "wfdcob"):
        norm, floor = method.get("norm", "l2"), method.get("dn_floor", "eig")
        if norm not in ("l2", "max"):
            raise ConfigError(f"method.norm must be l2 or max, got {norm!r}")
        if floor not in ("eig", "std", "none"):
            raise ConfigError(f"method.dn_floor must be eig, std or none, got {floor!r}")
        geo.update(norm=norm, dn_floor=floor, abbreviate=bool(method.get("abbreviate", True)))
        resolved_method.update(norm=norm, dn_floor=floor, abbreviate=geo["abbreviate"])
    if mname == "dcob":
        intervals = tuple(float(g) for g in _pick("intervals", method, per))
        if not intervals or min(intervals) <= 0:
            raise ConfigError(f"method.intervals must be a non-empty list of positive factors, got {list(intervals)}")
        aset = DCOB(**geo, intervals=intervals)
        resolved_method.update(intervals=list(intervals))
    elif mname == "wfdcob":
        ranges = tuple((float(a), float(b)) for a, b in _pick("interval_ranges", method, per))
        for a, b in ranges:
            if not 0 < a <= b:
                raise ConfigError(f"method.interval_ranges: each range needs 0 < start <= end, got ({a}, {b})")
        unit = method.get("interval_unit_from", "centre")
        if unit not in ("centre", "target"):
            raise ConfigError(f"method.interval_unit_from must be centre or target, got {unit!r}")
        Fn = float(method.get("Fn", 1.0))
        if Fn <= 0:
            raise ConfigError(f"method.Fn must be > 0, got {Fn}")
        aset = WFDCOB(**geo, interval_ranges=ranges, Fn=Fn, C=float(method["C"]), eps=float(method["eps"]),
                      interval_unit_from=unit)
        resolved_method.update(interval_ranges=[list(r) for r in ranges], Fn=Fn, C=aset.C, eps=aset.eps,
                               interval_unit_from=unit)
    else:
        wires = int(_pick("wires", method, per))
        if wires < 1:
            raise ConfigError(f"method.wires must be >= 1, got {wires}")
        half = float(_pick("u_range", method, per))
        if half <= 0:
            raise ConfigError(f"method.u_range must be > 0, got {half}")
        T_wf = float(method.get("T_wf", 0.1))
        if T_wf <= 0:
            raise ConfigError(f"method.T_wf must be > 0, got {T_wf}")
        q = env.q_dim
        aset = WireFitting(**{k: v for k, v in geo.items()}, wires=wires, u_low=(-half,) * q, u_high=(half,) * q,
                           T_wf=T_wf, C=float(method["C"]), eps=float(method["eps"]),
                           normalized=bool(method.get("normalized", True)))
        resolved_method.update(wires=wires, u_range=half, T_wf=T_wf, C=aset.C, eps=aset.eps,
                               normalized=aset.normalized)
    resolved_method.update(grad_clip=lcfg.grad_clip, trace_max=lcfg.trace_max)
    sweep = {}
    for k, v in (cfg.get("sweep") or {}).items():
        if v is None:
            continue
        if k not in lkeys:
            raise ConfigError(f"sweep.{k} is not sweepable; choose from {', '.join(lkeys)}")
        vals = [float(x) for x in (v if isinstance(v, (list, tuple)) else [v])]
        if not vals:
            raise ConfigError(f"sweep.{k} is an empty list")
        for x in vals:
            try:
                LearnerConfig(**{**{q: float(w) for q, w in lvals.items()}, k: x}).validate()
            except ValueError as e:
                raise ConfigError(f"sweep.{k}: {e}") from None
        sweep[k] = vals
    devices = cfg.get("devices")
    if devices is not None and int(devices) < 1:
        raise ConfigError(f"devices must be >= 1 or null, got {devices}")
    resolved = {
        "method": resolved_method, "task": {"name": task["name"], "env": dict(task.get("env") or {})},
        "bf": bf_info, "seeds": seeds, "seed": int(cfg.get("seed", 0)), "episodes": episodes, "chunk": chunk,
        "learner": {k: float(v) for k, v in lvals.items()}, "sweep": sweep,
        "devices": None if devices is None else int(devices), "pad": bool(cfg.get("pad", True)),
        "loop": {k: getattr(loop, k) for k in ("sync_actions", "finish_action", "bootstrap_terminal",
                                               "select_before_update", "decide_fraction")},
    }
    return env, aset, lcfg, loop, resolved
