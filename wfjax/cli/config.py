"""From a composed config (``configs/``) to a typed :class:`Config`: the validated sections of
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
from ..core.schema import (ConfigError, LearnerConfig, MethodConfig, LoopConfig, RunConfig, Session, as_bool,
                           as_f32, as_float, as_int32, as_list, as_str, sweepable)
from ..envs import build_env, env_class, env_options
from ..envs.options import TASK_OPTIONS, option_fields, option_type
from .options import CONFIG_DIR, check_task, choices, sections

__all__ = ["CONFIG_DIR", "Config", "ConfigError", "build", "check_task", "choices", "make_env", "make_basis"]


def _as_point(key: str, v) -> tuple[float, float]:
    return tuple(as_f32(key, x) for x in as_list(key, v, 2))


# an env option's conversion by its type (numbers: finite float32 or int32), null passing through;
# any other type (a plug-in's keyword without an annotation or default): the value as given
_CONV = {float: as_f32, int: as_int32, bool: as_bool, str: as_str, "tuple[float, float]": _as_point}


def _any(key: str, v):
    return v


def env_option_types(task: str) -> dict:
    """``task.env`` key -> its type (``float``, ``int``, ``bool``, ``str``, an annotation's text, or None:
    any value): a built-in task's from its options dataclass (:data:`wfjax.envs.options.TASK_OPTIONS`,
    without importing the env), a plug-in task's from its class (:func:`wfjax.envs.env_options`: its
    ``Options`` dataclass if it has one, else its constructor keywords)."""
    if isinstance(task, str) and task in TASK_OPTIONS:
        return {f.name: option_type(f) for f in option_fields(TASK_OPTIONS[task])}
    try:
        cls = env_class(task)
    except ValueError as e:  # a plug-in task that does not load (wfjax.envs.env_class)
        raise ConfigError(str(e)) from None
    return {k: t for k, (t, _) in env_options(cls).items()}


def _env_options(opts: dict, types: dict) -> dict:
    """task.env of a task, each value checked for its type (one-line errors naming the key)."""
    unknown = sorted(set(opts) - set(types))
    if unknown:
        raise ConfigError(f"unknown task.env key {unknown[0]!r}; valid keys: {', '.join(types)}")
    return {k: None if v is None else _CONV.get(types[k], _any)(f"task.env.{k}", v) for k, v in opts.items()}


def make_env(task: dict, physics: str = "auto", physics_threads: int = 0):
    """The task's env (:func:`wfjax.envs.build_env`); ``physics``/``physics_threads`` choose the humanoid's
    engine (the maze has none)."""
    name = task["name"]
    kwargs = _env_options(dict(task.get("env") or {}), env_option_types(name))  # null passes through: "the MJCF's value" / "task default"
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


GENERATED = ("grid", "joint_bubbles")  # basis kinds computed at run time (their floats may differ between machines)


def _prefer_recorded(net: ngnet.NGnet, recorded: ngnet.NGnet | None) -> ngnet.NGnet:
    """``net`` as generated here, unless a run folder ``recorded`` other units (another machine's
    floating point): then the recorded set. A set read back from bf.dat equals the generated one in
    its centres and precisions but not in every derived float, so the generated one is kept where
    it is the same (a resume on the machine that trained stays bit-identical)."""
    from ..io.runfiles import basis_digest

    if recorded is None or basis_digest(net) == basis_digest(recorded):
        return net
    return recorded


def make_basis(task: dict, bf_override: str | None, root: Path | None = None, env=None,
               recorded: ngnet.NGnet | None = None) -> tuple[ngnet.NGnet, dict]:
    """The task's basis-function set (or the .dat file ``bf_override``, checked by
    :class:`wfjax.core.schema.RunConfig`) and a description of where it came from: a file of the
    package's data folder by its name alone (so a run folder resumes from any checkout), any other
    file by its absolute path; ``joint_bubbles``: generated over the driven joints' range box of
    ``env`` (its ``joint_box()``). ``recorded``: for a :data:`GENERATED` kind, the set a run folder
    recorded (its ``bf.dat``), used where the set generated here differs from it: the repulsion
    packing of ``joint_bubbles`` iterates a chaotic map, whose last bits depend on the machine's
    floating point."""
    if bf_override:
        path = Path(bf_override)
        if not path.is_absolute() and root is not None and not path.exists():
            path = root / path
        return ngnet.load_dat(path), {"kind": "file", "path": str(path.resolve())}
    spec = dict(task["bf"])
    kind = spec.pop("kind")
    if kind == "grid":
        seed = int(spec.pop("seed", 0))
        return _prefer_recorded(ngnet.grid_set(jax.random.PRNGKey(seed), **spec), recorded), \
            {"kind": "grid", "seed": seed, **spec}
    if kind == "file":
        return ngnet.load_dat(ngnet.package_data(spec["path"])), {"kind": "file", "path": str(spec["path"])}
    if kind == "joint_bubbles" and env is not None and env.capabilities.joint_box:
        from ..core import basis

        units, seed, margin = int(spec["units"]), int(spec.get("seed", 0)), float(spec.get("margin", 0.1))
        low, high, dims = env.joint_box()
        net = _prefer_recorded(basis.bubbles(units, low, high, dims, env.obs_dim, margin=margin, seed=seed), recorded)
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
    sweep: dict[str, list[float]]  # sweepable learner value (or method.<key>) -> its grid values
    bf: dict  # where the basis functions came from
    env: Any
    aset: Any

    @property
    def settings(self) -> list[dict[str, float]]:
        """The sweep's grid of learner settings (:func:`wfjax.io.sweep.grid`; [{}] without a sweep)."""
        from ..io.sweep import grid

        return grid(self.sweep)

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
                "physics_threads": r.physics_threads, "loop": self.loop.as_dict(),
                **({} if r.env_steps is None else {"env_steps": r.env_steps})}  # absent when off: older runs' hashes hold


def _sweep(block: dict | None, learner: LearnerConfig, method: MethodConfig) -> dict[str, list[float]]:
    """sweep.<key>: a value or list of values of a sweepable learner key, each a valid LearnerConfig;
    sweep.method.<key> (kept as ``method.<key>``; a run's config.yaml holds it so): of a sweepable
    option of the chosen method (:func:`wfjax.core.schema.sweepable`), each a valid method section."""
    flat = {}
    for k, v in (block or {}).items():
        if k == "method" and (v is None or isinstance(v, dict)):
            flat.update({f"method.{mk}": mv for mk, mv in (v or {}).items()})
        else:
            flat[k] = v
    own = sweepable(type(method))
    out = {}
    for k, v in flat.items():
        if v is None:
            continue
        mk = k[len("method."):] if k.startswith("method.") else None
        if mk is None and k not in LearnerConfig.SWEEPABLE:
            raise ConfigError(f"sweep.{k} is not sweepable; choose from {', '.join(LearnerConfig.SWEEPABLE)}"
                              + "".join(f", method.{m}" for m in own))
        if mk is not None and mk not in own:
            raise ConfigError(f"sweep.{k} is not sweepable for method={method.name}; "
                              + (f"its sweepable options: {', '.join('method.' + m for m in own)}" if own else
                                 f"method={method.name} has no sweepable options (sweep the learner's: "
                                 f"{', '.join(LearnerConfig.SWEEPABLE)})"))
        vals = [as_float(f"sweep.{k}", x) for x in (v if isinstance(v, (list, tuple)) else [v])]
        if not vals:
            raise ConfigError(f"sweep.{k} is an empty list")
        for x in vals:
            try:
                dataclasses.replace(learner if mk is None else method, **{mk or k: x})
            except ConfigError as e:
                raise ConfigError(f"sweep.{k}: {e}") from None
        out[k] = vals
    return out


def recorded_basis(run_dir: Path, stored: dict) -> ngnet.NGnet | None:
    """The basis set a run folder recorded (``bf.dat``) where its config names a :data:`GENERATED`
    kind: the one its resume and evaluation use (:func:`make_basis`); None otherwise."""
    path = Path(run_dir) / "bf.dat"
    if (stored.get("bf") or {}).get("kind") not in GENERATED or not path.is_file():
        return None
    try:
        return ngnet.load_dat(path)
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path} (the run's record of its basis functions) cannot be read: {e}") from None


def build(cfg: dict, session: Session | None = None, recorded: ngnet.NGnet | None = None) -> Config:
    """Validate a composed config (plain dict) into a :class:`Config`. Each value is the first that
    is not null of: the command line / config file, the task's ``per_method`` entry, the task's own
    section, the default of :mod:`wfjax.core.schema`. ``recorded``: a run folder's generated basis
    set (:func:`recorded_basis`). ``session``: the config's :class:`Session`
    where the caller has parsed it already (each section is parsed once per command)."""
    run, session, mcfg, learner, loop, task = sections(cfg, session)  # wfjax.cli.options.sections: the precedence
    env = make_env(task, run.physics, run.physics_threads or 0)
    if loop.microbatch == "auto":  # the env's cpu_microbatch on the CPU backend (wfjax.core.batching), else off
        loop = dataclasses.replace(loop, microbatch=auto_cap(env))
    net, bf_info = make_basis(task, run.bf, env=env, recorded=recorded)
    if net.dim != env.obs_dim:
        raise ConfigError(f"basis functions have dimension {net.dim} but the {task['name']} state has {env.obs_dim}")
    aset = ACTION_SETS[mcfg.name].from_config(
        mcfg, net=net, cp_matrix=np.asarray(env.cp_matrix, np.float32), cd_matrix=cd_matrix(env),
        dt=float(env.control_dt), max_action_steps=int(round(5.0 / env.control_dt)))
    return Config(task=task["name"], task_env=dict(task.get("env") or {}), run=run, session=session, method=mcfg,
                  learner=learner, loop=loop, sweep=_sweep(cfg.get("sweep"), learner, mcfg), bf=bf_info, env=env,
                  aset=aset)
