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


# -- per-task metrics follow the capabilities (issue 36) ---------------------------------------------
def test_tasks_without_a_goal_get_no_goal_statistics(tmp_path):
    """A run's summary.json and its evaluation table have goal/success columns only for a task with
    a goal state: the logs of a crawl run (written from hand-made episode tables, nothing trained)."""
    import json
    from types import SimpleNamespace

    from wfjax.cli.evaluate import format_table
    from wfjax.cli.run import Run
    from wfjax.cli.train import compose
    from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_TIMEOUT

    run = Run(compose(["task=crawl", "seeds=2", "episodes=4", f"out={tmp_path}", "name=c"]), tmp_path / "c")
    assert not run.env.capabilities.goal_state
    returns = np.array([[1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5]], np.float32)
    outcomes = np.array([[OUTCOME_FAILURE] * 4, [OUTCOME_TIMEOUT, OUTCOME_FAILURE, OUTCOME_TIMEOUT, OUTCOME_TIMEOUT]])
    run.dir.mkdir(parents=True)
    rec = SimpleNamespace(returns=returns, lengths=np.full((2, 4), 10), outcomes=outcomes)
    summary = run.write_logs(rec, {})
    on_disk = json.loads((run.dir / "summary.json").read_text())
    for s in (summary, on_disk):
        assert not [k for k in s if "success" in k or "goal" in k], sorted(s)
        # windows of max(1, 4 // 20) = 1 episode: the fractions of the two learners per episode
        w = s["outcomes_by_window"]
        assert [r["failure_fraction"] for r in w] == [0.5, 1.0, 0.5, 0.5]
        assert [r["timeout_fraction"] for r in w] == [0.5, 0.0, 0.5, 0.5]
    assert on_disk["final_mean_return"] == pytest.approx((4.0 + 0.5) / 2)
    row = {"learner": 0, "setting": 0, "seed_index": 0, "episodes_trained": 4, "mean_return": 1.0, "std_return": 0.0,
           "failure_rate": 1.0, "mean_length": 10.0}
    result = {"method": "wfdcob", "task": "crawl", "step": 1, "checkpoint_reason": "final", "eval_episodes": 1,
              "goal_state": False, "episodes_trained": [4],
              "policies": {"greedy": {"per_learner": [row], "identical_episodes": False,
                                      "overall": {"mean_return": 1.0, "std_of_learner_means": 0.0, "mean_length": 10.0}}}}
    text = format_table(result)
    assert "success" not in text and "mean ret" in text and "deterministic" not in text
