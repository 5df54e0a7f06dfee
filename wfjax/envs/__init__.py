"""The tasks: the navigation maze (:mod:`.nav`) and the humanoid's crawl and jump (:mod:`.humanoid`)."""

from __future__ import annotations

import importlib
import os

# task name -> (module:class, the constructor keywords that make the class that task)
TASKS = {"nav": ("nav:Navigation", {}), "crawl": ("humanoid:Humanoid", {"task": "crawl"}),
         "jump": ("humanoid:Humanoid", {"task": "jump"}),
         # Gymnasium's v5 MuJoCo locomotion robots (the optional extra gym)
         "hopper": ("mujoco_task:MujocoTask", {"robot": "hopper"}),
         "walker2d": ("mujoco_task:MujocoTask", {"robot": "walker2d"}),
         "halfcheetah": ("mujoco_task:MujocoTask", {"robot": "halfcheetah"})}


def env_class(task: str) -> type:
    """The env class of task ``task`` (a key of :data:`TASKS`), its module imported on demand (the
    humanoid's loads MuJoCo); its ``capabilities`` say what it can do before one is built."""
    module, name = TASKS[task][0].split(":")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


def build_env(task: str, physics: str = "auto", physics_threads: int = 0, **options):
    """Task ``task``'s env from its constructor keywords ``options``; ``physics`` / ``physics_threads``
    choose the engine of an env that has one (``capabilities.physics_engine``; the maze has none)."""
    cls = env_class(task)
    engine = {"physics": physics, "physics_threads": physics_threads} if cls.capabilities.physics_engine else {}
    return cls(**TASKS[task][1], **engine, **options)


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1: C MuJoCo's default threads and
    the training command's ``cpu_devices=auto`` (imports nothing heavy)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # no sched_getaffinity (macOS)
        return os.cpu_count() or 1
