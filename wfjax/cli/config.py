"""From a composed config (``wfjax/configs/``) to a typed :class:`Config`: the validated sections of
:mod:`wfjax.core.schema` (the only defaults) and the env and action set they build.

Precedence for every value: the command line / config file when not null, else the task's
``per_method`` entry, else the task's own value, else the schema default. All checks run before
anything is compiled, and every error is one line naming the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ..core import ngnet
from ..core.action_sets import ACTION_SETS
from ..core.batching import auto_cap
from ..core.schema import (ConfigError, LearnerConfig, LoopConfig, MethodConfig, RunConfig, Session, as_bool,
                           as_f32, as_float, as_int32, as_list, as_str, method_config)
from ..envs import TASKS, build_env

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"  # wfjax/configs, package data (also in a wheel)

__all__ = ["CONFIG_DIR", "Config", "ConfigError", "build", "choices", "make_env", "make_basis"]


def choices(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))


HUMANOID_ENV = {"gains": str, "physics_dt": float, "iterations": int, "ls_iterations": int, "self_collision": bool,
                "armature": float, "max_time": float, "friction": float, "contact_timeconst": float,
                "contact_dampratio": float, "noslip_iterations": int, "cone": str,
                "collide_all": bool}


NAV_ENV = {"start": "point", "goal": "point", "goal_radius": float, "max_power": float, "wind1": float,
           "wind2": float, "step_cost": float, "exit_penalty": float, "goal_reward": float, "max_time": float,
           "walls": bool}

GYM_ENV = {"joints": str, "kp": float, "kd": float, "clip": float, "max_steps": int}  # wfjax.envs.mujoco_task.MujocoTask

ENV_OPTIONS = {"nav": NAV_ENV, "crawl": HUMANOID_ENV, "jump": HUMANOID_ENV,
               "hopper": GYM_ENV, "walker2d": GYM_ENV, "halfcheetah": GYM_ENV}  # task -> task.env keys and types


def _as_point(key: str, v) -> tuple[float, float]:
    return tuple(as_f32(key, x) for x in as_list(key, v, 2))


def _env_options(opts: dict, types: dict) -> dict:
    """task.env of a task, each value checked for its type (numbers: finite float32 or int32; one-line
    errors naming the key)."""
    unknown = sorted(set(opts) - set(types))
    if unknown:
        raise ConfigError(f"unknown task.env key {unknown[0]!r}; valid keys: {', '.join(types)}")
    conv = {float: as_f32, int: as_int32, bool: as_bool, str: as_str, "point": _as_point}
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
        raise ConfigError("task.env: " + " ".join(str(e).split())) from None  # one line, whatever raised it
    except ImportError as e:  # an optional extra that is not installed (the MuJoCo tasks' gymnasium)
        raise ConfigError(f"task={name}: " + " ".join(str(e).split())) from None


def cd_matrix(env) -> np.ndarray:
    """Ĉ_d such that C_d(x) = Ĉ_d x (C_d is linear for every task)."""
    # one compiled function rather than a dozen eager ops, each a compile (or cache read) at start-up
    return np.asarray(jax.jit(jax.jacobian(env.cd))(np.zeros(env.obs_dim, np.float32)), np.float32)


def make_basis(task: dict, bf_override: str | None, root: Path | None = None, env=None) -> tuple[ngnet.NGnet, dict]:
    """The task's basis-function set (or the .dat file ``bf_override``, checked by
    :class:`wfjax.core.schema.RunConfig`) and a description of where it came from: a file of the
    package's data folder by its name alone (so a run folder resumes from any checkout), any other
    file by its absolute path; ``joint_bubbles``: generated over the driven joints' range box of
    ``env`` (its ``joint_box()``)."""
    if bf_override:
        path = Path(bf_override)
        if not path.is_absolute() and root is not None and not path.exists():
            path = root / path
        return ngnet.load_dat(path), {"kind": "file", "path": str(path.resolve())}
    spec = dict(task["bf"])
    kind = spec.pop("kind")
    if kind == "grid":
        seed = int(spec.pop("seed", 0))
        return ngnet.grid_set(jax.random.PRNGKey(seed), **spec), {"kind": "grid", "seed": seed, **spec}
    if kind == "file":
        return ngnet.load_dat(ngnet.package_data(spec["path"])), {"kind": "file", "path": str(spec["path"])}
    if kind == "joint_bubbles" and env is not None and env.capabilities.joint_box:
        from ..core import basis

        units, seed, margin = int(spec["units"]), int(spec.get("seed", 0)), float(spec.get("margin", 0.1))
        low, high, dims = env.joint_box()
        net = basis.bubbles(units, low, high, dims, env.obs_dim, margin=margin, seed=seed)
        return net, {"kind": kind, "units": units, "seed": seed, "margin": margin}
    raise ConfigError(f"unknown basis-function kind {kind!r}; choose grid, file or joint_bubbles (MuJoCo tasks)")


@dataclasses.dataclass(frozen=True)
class Config:
    """A validated run configuration (every default filled in) and the env and action set it builds."""

    task: str
    task_env: dict  # task.env as given (null: the env's own default)
    run: RunConfig
    session: Session
    method: MethodConfig
    learner: LearnerConfig
    loop: LoopConfig  # microbatch resolved against the env
    sweep: dict[str, list[float]]  # sweepable learner value -> its grid values
    bf: dict  # where the basis functions came from
    env: Any
    aset: Any

    @property
    def resolved(self) -> dict:
        """The configuration as a run folder's ``config.yaml`` holds it (checkpoints store its hash),
        less the CPU devices the run trains on, which :class:`~wfjax.cli.run.Run` adds."""
        r = self.run
        return {"method": {"name": self.method.name, **self.method.as_dict()},
                "task": {"name": self.task, "env": dict(self.task_env)}, "bf": dict(self.bf), "seeds": r.seeds,
                "seed": r.seed, "episodes": r.episodes, "chunk": r.chunk, "learner": self.learner.schedule(),
                "sweep": {k: list(v) for k, v in self.sweep.items()}, "devices": r.devices, "pad": r.pad,
                "physics": self.env.physics if self.env.capabilities.physics_engine else None,
                "physics_threads": r.physics_threads, "loop": self.loop.as_dict()}


def _sweep(block: dict | None, learner: LearnerConfig) -> dict[str, list[float]]:
    """sweep.<key>: a value or list of values of a sweepable learner key, each a valid LearnerConfig."""
    out = {}
    for k, v in (block or {}).items():
        if v is None:
            continue
        if k not in LearnerConfig.SWEEPABLE:
            raise ConfigError(f"sweep.{k} is not sweepable; choose from {', '.join(LearnerConfig.SWEEPABLE)}")
        vals = [as_float(f"sweep.{k}", x) for x in (v if isinstance(v, (list, tuple)) else [v])]
        if not vals:
            raise ConfigError(f"sweep.{k} is an empty list")
        for x in vals:
            try:
                dataclasses.replace(learner, **{k: x})
            except ConfigError as e:
                raise ConfigError(f"sweep.{k}: {e}") from None
        out[k] = vals
    return out


def build(cfg: dict) -> Config:
    """Validate a composed config (plain dict) into a :class:`Config`. Each value is the first that
    is not null of: the command line / config file, the task's ``per_method`` entry, the task's own
    section, the default of :mod:`wfjax.core.schema`."""
    method, task = dict(cfg["method"]), dict(cfg["task"])
    per = dict((task.get("per_method") or {}).get(method.get("name")) or {})
    run = RunConfig.layered(cfg, {k: task.get(k) for k in ("seeds", "episodes", "chunk")})
    session = Session.from_mapping(cfg)
    mcfg = method_config(method.get("name"), method, per)
    learner = LearnerConfig.layered(cfg.get("learner"), per, task.get("learner"), grad_clip=mcfg.grad_clip,
                                    trace_max=mcfg.trace_max)
    loop = LoopConfig.layered(cfg.get("loop"), {"sync_actions": task.get("sync_actions")}, episodes=run.episodes)
    env = make_env(task, run.physics, run.physics_threads or 0)
    if loop.microbatch == "auto":  # the env's cpu_microbatch on the CPU backend (wfjax.core.batching), else off
        loop = dataclasses.replace(loop, microbatch=auto_cap(env))
    net, bf_info = make_basis(task, run.bf, env=env)
    if net.dim != env.obs_dim:
        raise ConfigError(f"basis functions have dimension {net.dim} but the {task['name']} state has {env.obs_dim}")
    aset = ACTION_SETS[mcfg.name].from_config(
        mcfg, net=net, cp_matrix=np.asarray(env.cp_matrix, np.float32), cd_matrix=cd_matrix(env),
        dt=float(env.control_dt), max_action_steps=int(round(5.0 / env.control_dt)))
    return Config(task=task["name"], task_env=dict(task.get("env") or {}), run=run, session=session, method=mcfg,
                  learner=learner, loop=loop, sweep=_sweep(cfg.get("sweep"), learner), bf=bf_info, env=env,
                  aset=aset)
