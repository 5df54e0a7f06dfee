"""From a composed config (``wfjax/configs/``) to validated objects: env, action set, learner and loop.

Precedence for every method/learner value: the command line / method file when not null, else the
task's ``per_method`` default, else the task's ``learner`` default. All checks run before anything
is compiled, and every error is one line naming the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import jax
import numpy as np

from . import ngnet
from .batching import auto_cap
from .action_sets import DCOB, WFDCOB, WireFitting
from .envs import TASKS, build_env
from .learner import LearnerConfig
from .training import LoopConfig

CONFIG_DIR = Path(__file__).resolve().parent / "configs"  # package data (also in a wheel)
METHODS = ("dcob", "wfdcob", "wf")


class ConfigError(ValueError):
    """A configuration value is invalid (the message is one line)."""


def choices(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


def _pick(key: str, *sources: dict, default: Any = None):
    for src in sources:
        if src is not None and src.get(key) is not None:
            return src[key]
    return default


def as_float(key: str, v) -> float:
    """A number (``.inf``/``inf`` allowed); anything else is a one-line ConfigError naming ``key``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ConfigError(f"{key} must be a number, got {v!r}")
    try:
        return float(v.replace(".inf", "inf")) if isinstance(v, str) else float(v)
    except ValueError:
        raise ConfigError(f"{key} must be a number, got {v!r}") from None


def as_int(key: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key} must be an integer, got {v!r}")
    return int(v)


def as_bool(key: str, v) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{key} must be true or false, got {v!r}")
    return v


def as_str(key: str, v) -> str:
    if not isinstance(v, str):
        raise ConfigError(f"{key} must be a string, got {v!r}")
    return v


def as_list(key: str, v, length: int | None = None) -> list:
    if not isinstance(v, (list, tuple)) or (length is not None and len(v) != length):
        what = "a list" if length is None else f"a list of {length} values"
        raise ConfigError(f"{key} must be {what}, got {v!r}")
    return list(v)


def _microbatch(value, env) -> int:
    """loop.microbatch: an int (0 = off) or "auto" = the env's ``cpu_microbatch`` on the CPU backend
    (the MJX humanoid: 32, see wfjax.batching), off elsewhere."""
    if value in (None, "auto"):
        return auto_cap(env)
    n = as_int("loop.microbatch", value)
    if n < 0:
        raise ConfigError(f"loop.microbatch must be >= 0 (0: off) or auto, got {n}")
    return n


PHYSICS = ("auto", "mujoco", "mjx")


def physics_options(cfg: dict) -> tuple[str, int]:
    """The top-level ``physics`` (auto|mujoco|mjx) and ``physics_threads`` (null: all cores, else >= 1)."""
    physics = cfg.get("physics") or "auto"
    if physics not in PHYSICS:
        raise ConfigError(f"physics must be one of {', '.join(PHYSICS)}, got {physics!r}")
    threads = cfg.get("physics_threads")
    if threads is not None and as_int("physics_threads", threads) < 1:
        raise ConfigError(f"physics_threads must be >= 1 (null: all cores), got {threads}")
    return physics, int(threads or 0)


HUMANOID_ENV = {"gains": str, "physics_dt": float, "iterations": int, "ls_iterations": int, "self_collision": bool,
                "armature": float, "max_time": float, "friction": float, "contact_timeconst": float,
                "contact_dampratio": float, "noslip_iterations": int, "cone": str,
                "collide_all": bool}


NAV_ENV = {"start": "point", "goal": "point", "goal_radius": float, "max_power": float, "wind1": float,
           "wind2": float, "step_cost": float, "exit_penalty": float, "goal_reward": float, "max_time": float,
           "walls": bool}

ENV_OPTIONS = {"nav": NAV_ENV, "crawl": HUMANOID_ENV, "jump": HUMANOID_ENV}  # task -> task.env keys and types


def _as_point(key: str, v) -> tuple[float, float]:
    return tuple(as_float(key, x) for x in as_list(key, v, 2))


def _env_options(opts: dict, types: dict) -> dict:
    """task.env of a task, each value checked for its type (one-line errors naming the key)."""
    unknown = sorted(set(opts) - set(types))
    if unknown:
        raise ConfigError(f"unknown task.env key {unknown[0]!r}; valid keys: {', '.join(types)}")
    conv = {float: as_float, int: as_int, bool: as_bool, str: as_str, "point": _as_point}
    return {k: None if v is None else conv[types[k]](f"task.env.{k}", v) for k, v in opts.items()}


def make_env(task: dict, physics: str = "auto", physics_threads: int = 0):
    """The task's env (:func:`wfjax.envs.build_env`); ``physics``/``physics_threads`` choose the humanoid's
    engine (the maze has none)."""
    name = task["name"]
    if not isinstance(name, str) or name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
    kwargs = _env_options(dict(task.get("env") or {}), ENV_OPTIONS[name])  # null passes through: "the MJCF's value" / "task default"
    try:
        return build_env(name, physics, physics_threads, **kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"task.env: {e}") from None


def cd_matrix(env) -> np.ndarray:
    """Ĉ_d such that C_d(x) = Ĉ_d x (C_d is linear for every task)."""
    return np.asarray(jax.jacobian(env.cd)(np.zeros(env.obs_dim, np.float32)), np.float32)


def make_basis(task: dict, bf_override, root: Path | None = None) -> tuple[ngnet.NGnet, dict]:
    """The task's basis-function set (or a .dat file) and a description of where it came from."""
    if bf_override is not None and bf_override != "" and not isinstance(bf_override, str):
        raise ConfigError(f"bf must be a path to a .dat file or null, got {bf_override!r}")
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

    seeds = as_int("seeds", _pick("seeds", cfg, task, default=25))
    if seeds < 1:
        raise ConfigError(f"seeds must be >= 1, got {seeds}")
    episodes = as_int("episodes", _pick("episodes", cfg, task))
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    chunk = as_int("chunk", _pick("chunk", cfg, task, default=500))
    if chunk < 1:
        raise ConfigError(f"chunk must be >= 1, got {chunk}")

    lkeys = ("gamma", "lam", "alpha0", "alpha_decay", "alpha_min", "tau0", "tau_decay", "tau_min")
    lvals = {k: _pick(k, cl, per, tl) for k in lkeys}
    missing = [k for k, v in lvals.items() if v is None]
    if missing:
        raise ConfigError(f"learner values missing for {mname} on {task['name']}: {', '.join(missing)}")
    lvals = {k: as_float(f"learner.{k}", v) for k, v in lvals.items()}
    lcfg = LearnerConfig(**lvals,
                         grad_clip=as_float("method.grad_clip", method.get("grad_clip", math.inf)),
                         trace_max=as_float("method.trace_max", method.get("trace_max", math.inf)))
    try:
        lcfg.validate()
    except ValueError as e:
        raise ConfigError(str(e)) from None

    lp = dict(cfg.get("loop") or {})
    loop = LoopConfig(episodes=episodes, sync_actions=as_bool("loop.sync_actions", _pick("sync_actions", lp, task, default=True)),
                      finish_action=as_bool("loop.finish_action", lp.get("finish_action", False)),
                      bootstrap_terminal=as_bool("loop.bootstrap_terminal", lp.get("bootstrap_terminal", False)),
                      select_before_update=as_bool("loop.select_before_update", lp.get("select_before_update", False)),
                      decide_fraction=as_float("loop.decide_fraction", lp.get("decide_fraction", 0.125)),
                      decide_passes=as_int("loop.decide_passes", lp.get("decide_passes", 0)))
    mb = lp.get("microbatch", "auto")
    if not 0 < loop.decide_fraction <= 1:
        raise ConfigError(f"loop.decide_fraction must be in (0, 1], got {loop.decide_fraction}")
    if loop.decide_passes < 0:
        raise ConfigError(f"loop.decide_passes must be >= 0 (0: until no learner waits), got {loop.decide_passes}")

    physics, physics_threads = physics_options(cfg)
    env = make_env(task, physics, physics_threads)
    loop = dataclasses.replace(loop, microbatch=_microbatch(mb, env))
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
        geo.update(norm=norm, dn_floor=floor, abbreviate=as_bool("method.abbreviate", method.get("abbreviate", True)),
                   hold_first=as_bool("method.hold_first", method.get("hold_first", False)))
        resolved_method.update(norm=norm, dn_floor=floor, abbreviate=geo["abbreviate"], hold_first=geo["hold_first"])
    if mname == "dcob":
        intervals = tuple(as_float("method.intervals", g) for g in as_list("method.intervals", _pick("intervals", method, per)))
        if not intervals or min(intervals) <= 0:
            raise ConfigError(f"method.intervals must be a non-empty list of positive factors, got {list(intervals)}")
        ad = _pick("abbreviate_distance", method, per, default="joints")
        if ad not in ("joints", "state"):
            raise ConfigError(f"method.abbreviate_distance must be joints or state, got {ad!r}")
        aset = DCOB(**geo, intervals=intervals, abbreviate_distance=ad)
        resolved_method.update(intervals=list(intervals), abbreviate_distance=ad)
    elif mname == "wfdcob":
        ranges = tuple(tuple(as_float("method.interval_ranges", x) for x in as_list("method.interval_ranges", r, 2))
                       for r in as_list("method.interval_ranges", _pick("interval_ranges", method, per)))
        if not ranges:
            raise ConfigError("method.interval_ranges must not be empty")
        for a, b in ranges:
            if not 0 < a <= b:
                raise ConfigError(f"method.interval_ranges: each range needs 0 < start <= end, got ({a}, {b})")
        unit = method.get("interval_unit_from", "centre")
        if unit not in ("centre", "target"):
            raise ConfigError(f"method.interval_unit_from must be centre or target, got {unit!r}")
        pnorm = method.get("project_norm")
        if pnorm not in (None, "l2", "max"):
            raise ConfigError(f"method.project_norm must be l2, max or null (= method.norm), got {pnorm!r}")
        Fn = as_float("method.Fn", method.get("Fn", 1.0))
        if Fn <= 0:
            raise ConfigError(f"method.Fn must be > 0, got {Fn}")
        aset = WFDCOB(**geo, interval_ranges=ranges, Fn=Fn, C=as_float("method.C", method["C"]), eps=as_float("method.eps", method["eps"]),
                      interval_unit_from=unit, project_norm=pnorm)
        resolved_method.update(interval_ranges=[list(r) for r in ranges], Fn=Fn, C=aset.C, eps=aset.eps,
                               interval_unit_from=unit, project_norm=pnorm)
    else:
        wires = as_int("method.wires", _pick("wires", method, per))
        if wires < 1:
            raise ConfigError(f"method.wires must be >= 1, got {wires}")
        half = as_float("method.u_range", _pick("u_range", method, per))
        if half <= 0:
            raise ConfigError(f"method.u_range must be > 0, got {half}")
        T_wf = as_float("method.T_wf", method.get("T_wf", 0.1))
        if T_wf <= 0:
            raise ConfigError(f"method.T_wf must be > 0, got {T_wf}")
        q = env.q_dim
        aset = WireFitting(**{k: v for k, v in geo.items()}, wires=wires, u_low=(-half,) * q, u_high=(half,) * q,
                           T_wf=T_wf, C=as_float("method.C", method["C"]), eps=as_float("method.eps", method["eps"]),
                           normalized=as_bool("method.normalized", method.get("normalized", True)))
        resolved_method.update(wires=wires, u_range=half, T_wf=T_wf, C=aset.C, eps=aset.eps,
                               normalized=aset.normalized)
    resolved_method.update(grad_clip=lcfg.grad_clip, trace_max=lcfg.trace_max)
    sweep = {}
    for k, v in (cfg.get("sweep") or {}).items():
        if v is None:
            continue
        if k not in lkeys:
            raise ConfigError(f"sweep.{k} is not sweepable; choose from {', '.join(lkeys)}")
        vals = [as_float(f"sweep.{k}", x) for x in (v if isinstance(v, (list, tuple)) else [v])]
        if not vals:
            raise ConfigError(f"sweep.{k} is an empty list")
        for x in vals:
            try:
                LearnerConfig(**{**{q: float(w) for q, w in lvals.items()}, k: x}).validate()
            except ValueError as e:
                raise ConfigError(f"sweep.{k}: {e}") from None
        sweep[k] = vals
    devices = cfg.get("devices")
    if devices is not None and as_int("devices", devices) < 1:
        raise ConfigError(f"devices must be >= 1 or null, got {devices}")
    resolved = {
        "method": resolved_method, "task": {"name": task["name"], "env": dict(task.get("env") or {})},
        "bf": bf_info, "seeds": seeds, "seed": as_int("seed", cfg.get("seed", 0)), "episodes": episodes, "chunk": chunk,
        "learner": {k: float(v) for k, v in lvals.items()}, "sweep": sweep,
        "devices": None if devices is None else int(devices), "pad": as_bool("pad", cfg.get("pad", True)),
        "cpu_devices": cfg.get("cpu_devices"),
        "physics": env.physics if env.capabilities.physics_engine else None, "physics_threads": cfg.get("physics_threads"),
        "loop": {k: getattr(loop, k) for k in ("sync_actions", "finish_action", "bootstrap_terminal",
                                               "select_before_update", "decide_fraction", "decide_passes", "microbatch")},
    }
    return env, aset, lcfg, loop, resolved
