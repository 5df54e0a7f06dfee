"""The task registry and what each env declares it can do (``Capabilities``): every declaration is
backed by the attributes its callers use, and no module outside the envs branches on a task's name
or probes an env's attributes."""

from __future__ import annotations

import re
from pathlib import Path

import jax
import numpy as np
import pytest

from wfjax.envs import TASKS, build_env, env_class
from wfjax.envs.base import Capabilities

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("task", list(TASKS))
def test_every_task_builds_its_class_and_backs_its_capabilities(task):
    cls = env_class(task)
    try:
        env = build_env(task, physics="mujoco", physics_threads=1)
    except ImportError as e:  # an optional extra (the MuJoCo tasks' gymnasium) is not installed
        pytest.skip(str(e))
    caps = cls.capabilities
    assert type(env) is cls and env.capabilities is caps and isinstance(caps, Capabilities)
    assert caps.draws_map == (env.obs_dim == 2)  # paths on the 2-D map are x itself
    if caps.renders_video:
        assert env.mj_model.nq == np.asarray(env.qpos(env.reset(jax.random.PRNGKey(0)))).shape[-1]
    if caps.physics_engine:
        assert env.physics == "mujoco" and env.n_sub >= 1 and env.task == task
    else:
        assert not hasattr(env, "physics")
    if caps.joint_box:
        low, high, dims = env.joint_box()
        assert len(dims) == env.q_dim and (np.asarray(low) < np.asarray(high)).all()
        assert (np.asarray(env.cp_matrix)[:, list(dims)] == np.eye(env.q_dim)).all()


def test_declared_capabilities():
    assert env_class("nav").capabilities == Capabilities(goal_state=True, draws_map=True)
    for task in ("crawl", "jump"):
        assert env_class(task).capabilities == Capabilities(renders_video=True, physics_engine=True)
    for task in ("hopper", "walker2d", "halfcheetah"):
        assert env_class(task).capabilities == Capabilities(renders_video=True, physics_engine=True, joint_box=True)


def test_the_engine_choice_reaches_an_env_that_has_one():
    assert build_env("jump", physics="mjx", max_time=1.0).physics == "mjx"
    assert build_env("nav", physics="mjx", goal_radius=0.2).goal_radius == 0.2  # the maze has no engine


def test_no_module_branches_on_a_task_name_or_probes_the_env():
    pattern = re.compile(r"""[!=]=\s*["'](nav|crawl|jump)["']|(hasattr|getattr)\(\s*[\w.]*env\w*\s*,""")
    files = [p for p in (REPO / "wfjax").rglob("*.py") if "envs" not in p.parts] + list((REPO / "benchmarks").glob("*.py"))
    assert len(files) > 20
    hits = [f"{p.relative_to(REPO)}:{i}: {line.strip()}" for p in files
            for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, hits
