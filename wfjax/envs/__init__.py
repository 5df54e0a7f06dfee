"""The tasks: the navigation maze (:mod:`.nav`), the humanoid's crawl and jump (:mod:`.humanoid`) and any
task a user defines in a module of their own (docs/tasks.md).

A task is named by one of

* a built-in name, a key of :data:`TASKS` (``nav``, ``crawl``, ``jump``);
* ``module:Class``, e.g. ``examples.pendulum:Pendulum``: a class following :class:`wfjax.envs.base.Env`
  in an importable module (its options are the fields of its ``Options`` dataclass if it has one, as
  the built-ins do (:mod:`wfjax.envs.options`), else its constructor keywords; its config defaults its
  ``defaults`` class attribute);
* the name of an entry point of the group :data:`ENTRY_POINT_GROUP` that an installed package declares
  (``[project.entry-points."wfjax.tasks"] pendulum = "mypackage.tasks:Pendulum"``).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import os

# task name -> (module:class, the constructor keywords that make the class that task)
TASKS = {"nav": ("nav:Navigation", {}), "crawl": ("humanoid:Humanoid", {"task": "crawl"}),
         "jump": ("humanoid:Humanoid", {"task": "jump"}),
         # Gymnasium's v5 MuJoCo locomotion robots (the optional extra gym)
         "hopper": ("mujoco_task:MujocoTask", {"robot": "hopper"}),
         "walker2d": ("mujoco_task:MujocoTask", {"robot": "walker2d"}),
         "halfcheetah": ("mujoco_task:MujocoTask", {"robot": "halfcheetah"})}

ENTRY_POINT_GROUP = "wfjax.tasks"

# what an env class must have (wfjax.envs.base.Env): methods, then class attributes
ENV_METHODS = ("reset", "step", "observe", "cp", "cd", "start_action")
ENV_ATTRIBUTES = ("obs_dim", "q_dim", "control_dt", "capabilities", "reward_terms", "cpu_microbatch")

# keys of a plug-in task's ``defaults`` (the task section of the config: what a task YAML file holds)
DEFAULT_KEYS = ("seeds", "episodes", "chunk", "sync_actions", "bf", "learner", "per_method")


def is_builtin(task: str) -> bool:
    return task in TASKS


def env_class(task: str) -> type:
    """The env class of task ``task`` (a built-in name, ``module:Class`` or an entry-point name), its
    module imported on demand (the humanoid's loads MuJoCo); its ``capabilities`` say what it can do
    before one is built. Anything else is a one-line ValueError."""
    if not isinstance(task, str) or not task:
        raise ValueError(f"task must be a name, got {task!r}")
    if task in TASKS:
        module, name = TASKS[task][0].split(":")
        return getattr(importlib.import_module(f"{__name__}.{module}"), name)
    return check_env_class(task, _load(task if ":" in task else _entry_point(task)))


def _entry_point(task: str) -> str:
    from importlib.metadata import entry_points

    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == task]
    if not found:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(sorted(TASKS))}, an entry point of group "
                         f"{ENTRY_POINT_GROUP!r}, or module:Class (e.g. examples.pendulum:Pendulum)")
    return found[0].value


def _load(spec: str):
    module, _, attr = spec.partition(":")
    if not module or not attr:
        raise ValueError(f"task {spec!r}: a plug-in task is module:Class, e.g. examples.pendulum:Pendulum")
    try:
        mod = _import(module)
    except Exception as e:  # noqa: BLE001 - any failure to import is the user's module's
        first = (str(e).strip().splitlines() or [""])[0]
        raise ValueError(f"task {spec!r}: module {module!r} does not import ({type(e).__name__}: {first}); "
                         "is its folder on PYTHONPATH?") from None
    obj = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"task {spec!r}: module {module!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def _import(module: str):
    """``module`` from ``sys.path``, else from the current folder (as ``python -m`` would find it: a
    checkout's ``examples``, a user's own folder), which is then added to the end of ``sys.path``."""
    import sys

    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        here = os.getcwd()
        if e.name != module.split(".")[0] or here in sys.path or "" in sys.path:
            raise
        sys.path.append(here)
        return importlib.import_module(module)


def check_env_class(spec: str, cls) -> type:
    """``cls`` if it is an env class (:class:`wfjax.envs.base.Env`, with a ``defaults`` dict whose keys
    are among :data:`DEFAULT_KEYS`); else a one-line ValueError naming what is missing."""
    from .base import Capabilities

    if not inspect.isclass(cls):
        raise ValueError(f"task {spec!r} is a {type(cls).__name__} object, not an env class (see wfjax.envs.base.Env)")
    missing = [m for m in ENV_METHODS if not callable(getattr(cls, m, None))]
    missing += [a for a in ENV_ATTRIBUTES if not hasattr(cls, a)]
    if missing:
        raise ValueError(f"task {spec!r}: {cls.__name__} is not an env class: it lacks {', '.join(missing)} "
                         "(see wfjax.envs.base.Env)")
    if not isinstance(cls.capabilities, Capabilities):
        raise ValueError(f"task {spec!r}: {cls.__name__}.capabilities must be a wfjax.envs.base.Capabilities")
    defaults = getattr(cls, "defaults", None)
    if not isinstance(defaults, dict) or "bf" not in defaults:
        raise ValueError(f"task {spec!r}: {cls.__name__}.defaults must be a dict of its config defaults with at "
                         f"least 'bf' (keys: {', '.join(DEFAULT_KEYS)})")
    unknown = sorted(set(defaults) - set(DEFAULT_KEYS))
    if unknown:
        raise ValueError(f"task {spec!r}: {cls.__name__}.defaults has unknown key {unknown[0]!r}; "
                         f"valid keys: {', '.join(DEFAULT_KEYS)}")
    return cls


_TYPES = {"float": float, "int": int, "bool": bool, "str": str}


def options_class(cls) -> type | None:
    """The options dataclass of env class ``cls`` (its ``Options`` class attribute, as the built-ins
    have, :mod:`wfjax.envs.options`), or None."""
    opts = getattr(cls, "Options", None)
    return opts if inspect.isclass(opts) and dataclasses.is_dataclass(opts) else None


def env_options(cls) -> dict:
    """An env's options -> (type, default): the fields of its ``Options`` dataclass if it has one
    (:func:`options_class`; those with a ``help``, :func:`wfjax.envs.options.option`, or else all),
    else its constructor keywords; the type ``float``, ``int``, ``bool``, ``str``, else the
    annotation's text (``"tuple[float, float]"``), from the annotation or the default's type (None:
    any value)."""
    from .options import option_fields, option_type

    opts = options_class(cls)
    if opts is not None:
        fields = option_fields(opts) or dataclasses.fields(opts)
        return {f.name: (option_type(f), _yaml_default(None if f.default is dataclasses.MISSING else f.default))
                for f in fields}
    engine = ("physics", "physics_threads") if cls.capabilities.physics_engine else ()
    out = {}
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) or p.name in engine:
            continue
        ann = p.annotation if isinstance(p.annotation, str) else getattr(p.annotation, "__name__", "")
        ann = ann.replace("| None", "").replace("None |", "").strip()
        default = None if p.default is p.empty else p.default
        kind = _TYPES.get(ann) or next((t for t in (bool, int, float, str) if type(default) is t), None)
        out[p.name] = (kind, _yaml_default(default))
    return out


def _yaml_default(v):
    return list(v) if isinstance(v, tuple) else v


def task_section(task: str) -> dict:
    """The config's task section of a plug-in task (what a task YAML file holds for a built-in one):
    its name, its class's ``defaults`` and ``env`` = its options at their defaults."""
    cls = env_class(task)
    return {"name": task, **cls.defaults, "env": {k: d for k, (_, d) in env_options(cls).items()}}


def build_env(task: str, physics: str = "auto", physics_threads: int = 0, **options):
    """Task ``task``'s env from its constructor keywords ``options``; ``physics`` / ``physics_threads``
    choose the engine of an env that has one (``capabilities.physics_engine``; the maze has none)."""
    cls = env_class(task)
    engine = {"physics": physics, "physics_threads": physics_threads} if cls.capabilities.physics_engine else {}
    return cls(**(TASKS[task][1] if task in TASKS else {}), **engine, **options)


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1: C MuJoCo's default threads and
    the training command's ``cpu_devices=auto`` (imports nothing heavy)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # no sched_getaffinity (macOS)
        return os.cpu_count() or 1
