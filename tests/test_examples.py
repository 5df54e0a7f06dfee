"""The example task defined outside the package (examples/pendulum.py, docs/tasks.md): its dynamics
against an independent float64 integration, and training it by DCOB from the command line with
``task=examples.pendulum:Pendulum``, resumed and evaluated."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # the checkout's root: ``examples`` imports as a package
    sys.path.insert(0, str(REPO))

from examples.pendulum import Pendulum  # noqa: E402
from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_TIMEOUT  # noqa: E402

SPEC = "examples.pendulum:Pendulum"


def _reference(env: Pendulum, phi, omega, targets):
    """Semi-implicit Euler of m l² φ̈ = −m g l sin φ − m l² b φ̇ + τ in float64, with the PD torque of
    the pendulum's docstring; per control step the reward terms summed over the substeps."""
    h = env.control_dt / env.n_sub
    out = []
    for q in targets:
        height = effort = 0.0
        for _ in range(env.n_sub):
            tau = np.clip(env.kp * (np.pi * q - phi) - env.kd * omega, -env.max_torque, env.max_torque)
            omega += h * (-env.gravity / env.length * np.sin(phi) - env.damping * omega
                          + tau / (env.mass * env.length ** 2))
            phi += h * omega
            height += 0.5 * (1 - np.cos(phi)) * h
            effort += -env.effort_cost * (tau / env.max_torque) ** 2 * h
        out.append((phi, omega, height, effort))
    return np.array(out)


def test_pendulum_follows_its_equation_of_motion_and_its_terms_sum_to_the_reward():
    env = Pendulum()
    step = jax.jit(env.step)
    s = env.reset(jax.random.PRNGKey(3))
    assert abs(float(s.phi)) <= env.start_noise and env.reward_terms == ("height", "effort")
    rng = np.random.default_rng(0)
    targets = np.repeat(rng.uniform(-1.0, 1.0, 20), 5)  # 100 control steps = 5 s, new target every 0.25 s
    ref = _reference(env, float(s.phi), 0.0, targets)
    got, rewards = [], []
    for q in targets:
        s, r, done, x = step(s, jnp.array([q], jnp.float32))
        got.append((float(s.phi), float(s.omega)))
        rewards.append(float(r))
        assert not bool(done)
        np.testing.assert_allclose(np.asarray(x), [float(s.phi) / np.pi, float(s.omega) / (2 * np.pi)], rtol=1e-6)
    np.testing.assert_allclose(np.array(got), ref[:, :2], rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(rewards, ref[:, 2] + ref[:, 3], rtol=1e-3, atol=1e-5)
    assert float(s.terms["height"]) == pytest.approx(ref[:, 2].sum(), rel=1e-3)
    assert float(s.terms["effort"]) == pytest.approx(ref[:, 3].sum(), rel=1e-3)
    assert float(s.terms["height"] + s.terms["effort"]) == pytest.approx(sum(rewards), rel=1e-4)
    assert ref[:, 2].max() > 0.0 and np.abs(ref[:, 0]).max() > 1.0  # it did swing


def test_pendulum_ends_by_the_time_limit_or_by_going_over_the_top():
    env = Pendulum(max_time=0.5)
    step = jax.jit(env.step)
    s = env.reset(jax.random.PRNGKey(0))
    for k in range(env.max_steps):
        s, r, done, _ = step(s, jnp.zeros(1, jnp.float32))
        assert bool(done) == (k == env.max_steps - 1)
    assert int(s.outcome) == OUTCOME_TIMEOUT and not bool(s.terminal)
    frozen, r, done, _ = step(s, jnp.ones(1, jnp.float32))  # after the end the pole is frozen, no reward
    assert bool(done) and float(r) == 0.0 and float(frozen.phi) == float(s.phi)
    s = env.reset(jax.random.PRNGKey(0)).replace(phi=jnp.float32(2.45 * np.pi), omega=jnp.float32(5.0))
    s, r, done, _ = step(s, jnp.full(1, 3.0, jnp.float32))
    assert bool(done) and bool(s.terminal) and int(s.outcome) == OUTCOME_FAILURE


def test_bad_options_and_commands_are_one_line_errors():
    with pytest.raises(ValueError, match="max_torque must be > 0"):
        Pendulum(max_torque=0.0)
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        Pendulum().step(Pendulum().reset(jax.random.PRNGKey(0)), jnp.zeros(2, jnp.float32))


def _train(tmp_path, *overrides):
    from wfjax.cli.train import train_main

    return train_main([f"task={SPEC}", f"out={tmp_path}", "progress=false", *overrides])


@pytest.mark.slow
def test_pendulum_trains_by_dcob_from_the_command_line_and_learns(tmp_path, monkeypatch, capsys):
    """DCOB learns the swing-up: over 4 learners, the mean return of episodes 151-200 exceeds that of
    the first 50 by a margin a learner that does not learn fails (the first episodes' returns, near
    random, are about 0.4; docs/tasks.md states what longer runs reach). Then the run resumes to more
    episodes and its greedy evaluation reports each reward term."""
    monkeypatch.chdir(REPO)
    assert _train(tmp_path, "method=dcob", "seeds=4", "episodes=200", "name=p") == 0
    run = tmp_path / "p"
    returns = np.loadtxt(run / "returns.csv", delimiter=",", skiprows=1)[:, 1:]
    assert returns.shape == (200, 4)
    early, late = returns[:50].mean(), returns[150:].mean()
    assert late > early + 0.8, (early, late)
    config = (run / "config.yaml").read_text()
    assert f"name: {SPEC}" in config  # resume and evaluate rebuild the task from its module:Class
    assert _train(tmp_path, f"resume={run}", "episodes=210") == 0
    assert np.loadtxt(run / "returns.csv", delimiter=",", skiprows=1).shape == (210, 5)
    from wfjax.cli.evaluate import evaluate, format_table

    result = evaluate(run, episodes=2, write=False)
    greedy = result["policies"]["greedy"]
    terms = greedy["overall"]["reward_terms"]
    assert list(terms) == ["height", "effort"] and terms["height"] > 0 >= terms["effort"]  # in the task's order
    assert terms["height"] + terms["effort"] == pytest.approx(greedy["overall"]["mean_return"], rel=1e-4, abs=1e-5)
    for row in greedy["per_learner"]:
        assert sum(row["reward_terms"].values()) == pytest.approx(row["mean_return"], rel=1e-4, abs=1e-5)
    assert "mean episode sum of each reward term: height" in format_table(result)
