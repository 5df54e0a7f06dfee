"""The MuJoCo tasks against Gymnasium's own v5 environments (issue 38): from the same initial state and
the same motor commands, the observations, each reward term, the healthy test (termination) and the
episode end agree with ``gymnasium.make("Hopper-v5")`` etc. step for step.

Tolerances (C MuJoCo, both the FFI handler and the callback): both simulate in float64 from the same
state with the same commands, so the trajectories are the same to the last bit and what differs is
this project's float32 view of them: observations within 1e-5·max(1, |x|); the control cost within
1e-6; the forward reward, a float32 difference of root positions divided by the control step,
within 4 ulp(|x|)/Δt + 1e-6; the healthy reward and termination exactly.
MJX simulates in float32, so its trajectory leaves Gymnasium's (float64) once the robot has fallen
and tumbles (chaotic contacts: the hopper's observations differ by ~1 after 500 steps of random
commands); it is checked one step at a time from Gymnasium's state, to the looser tolerances stated
in that test (``slow``: MJX compiles for minutes on a CPU).
"""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from wfjax.core import basis, trajectory  # noqa: E402
from wfjax.envs import build_env  # noqa: E402
from wfjax.envs import humanoid_physics as hp  # noqa: E402
from wfjax.envs.mujoco_task import MujocoTask  # noqa: E402

GYM_ID = {"hopper": "Hopper-v5", "walker2d": "Walker2d-v5", "halfcheetah": "HalfCheetah-v5"}
ROBOTS = tuple(GYM_ID)
STEPS = 500


@pytest.fixture(scope="module", params=ROBOTS)
def env(request):
    return MujocoTask(request.param, physics="mujoco")


def gym_env(robot: str, qpos, qvel):
    """Gymnasium's environment of ``robot`` set to the state (qpos, qvel) (float32 values, exact in float64)."""
    g = gym.make(GYM_ID[robot]).unwrapped
    g.reset(seed=0)
    g.set_state(np.asarray(qpos, np.float64), np.asarray(qvel, np.float64))
    return g


def rollout_ctrl(env, state, ctrls):
    """The task's outputs over motor commands ``ctrls`` (T, nu): terms, done, obs per step."""

    def f(s, c):
        s, terms, done, obs = env.step_ctrl(s, c)
        return s, (terms, done, obs, s.outcome)

    return jax.jit(lambda s, c: jax.lax.scan(f, s, c))(state, jnp.asarray(ctrls, jnp.float32))[1]


def dcob_commands(env, state, key, steps: int):
    """Motor commands of random DCOB actions: target q_trg a basis-function centre of the task's
    joint_bubbles set, interval factor from (0.075, 0.1, 0.2), the cubic of eqs. (9)-(10) from the
    current angles with T_f = g·max|Δq| (eq. 12), followed to its end, q^d mapped by the PD law."""
    low, high, dims = env.joint_box()
    centres = jnp.asarray(np.asarray(basis.bubbles(60, low, high, dims, env.obs_dim).mu)[:, list(dims)], jnp.float32)
    g_set = jnp.asarray([0.075, 0.1, 0.2], jnp.float32)

    def new_action(s, k):
        k1, k2 = jax.random.split(k)
        q0 = env.cp(env.observe(s))
        qf = centres[jax.random.randint(k1, (), 0, centres.shape[0])]
        T = jnp.maximum(g_set[jax.random.randint(k2, (), 0, 3)] * trajectory.interval_unit(qf, q0), env.control_dt)
        return q0, qf, T, jnp.int32(0)

    def f(carry, k):
        s, (q0, qf, T, j) = carry
        t = (j + 1).astype(jnp.float32) * env.control_dt
        q_des = trajectory.cubic(q0, qf, jnp.zeros_like(qf), jnp.zeros_like(qf), T, t)
        ctrl = env.pd_ctrl(s, q_des)
        s, _, _, _ = env.step_ctrl(s, ctrl)
        act = jax.tree.map(lambda a, b: jnp.where(t >= T, a, b), new_action(s, k), (q0, qf, T, j + 1))
        return (s, act), ctrl

    k0, ks = jax.random.split(key)
    run = jax.jit(lambda s: jax.lax.scan(f, (s, new_action(s, k0)), jax.random.split(ks, steps))[1])
    return np.asarray(run(state))


def check_against_gym(env, state, ctrls):
    """Step the task and Gymnasium with ``ctrls`` from ``state``; assert the stated tolerances."""
    terms, done, obs, outcome = (jax.tree.map(np.asarray, a) for a in rollout_ctrl(env, state, ctrls))
    g = gym_env(env.robot, env.qpos(state), env.qvel(state))
    assert g.dt == pytest.approx(env.control_dt) and g.frame_skip == env.n_sub
    first_end = None
    for i, c in enumerate(ctrls):
        o, _, terminated, _, info = g.step(np.asarray(c, np.float64))  # Gymnasium keeps stepping past termination
        x = g.data.qpos[0]
        np.testing.assert_allclose(obs[i], o, rtol=1e-5, atol=1e-5, err_msg=f"obs at step {i}")
        fwd_tol = 4 * np.spacing(np.float32(max(1.0, abs(x)))) / env.control_dt + 1e-6
        assert abs(terms["reward_forward"][i] - info["reward_forward"]) <= fwd_tol, i
        assert abs(terms["reward_ctrl"][i] - info["reward_ctrl"]) <= 1e-6, i
        assert set(terms) == {k for k in info if k.startswith("reward_")}
        if "reward_survive" in terms:
            assert terms["reward_survive"][i] == info["reward_survive"], i
        if terminated and first_end is None:
            first_end = i
        assert bool(done[i]) == (first_end is not None and i >= first_end), i  # sticky from the first termination
    if first_end is not None:
        assert outcome[-1] == 3  # OUTCOME_FAILURE
    return first_end


def test_random_commands_match_gymnasium(env):
    state = jax.jit(env.reset)(jax.random.PRNGKey(1))
    lo, hi = env.mj_model.actuator_ctrlrange.T
    ctrls = np.random.default_rng(0).uniform(lo, hi, (STEPS, env.nu)).astype(np.float32)
    first_end = check_against_gym(env, state, ctrls)
    assert (first_end is None) == (env.robot == "halfcheetah")  # random commands topple hopper and walker


@pytest.mark.slow
def test_dcob_commands_match_gymnasium(env):
    state = jax.jit(env.reset)(jax.random.PRNGKey(2))
    ctrls = dcob_commands(env, state, jax.random.PRNGKey(3), STEPS)
    assert ctrls.shape == (STEPS, env.nu) and np.abs(ctrls).max() <= 1.0
    assert len(np.unique(ctrls.round(3), axis=0)) > STEPS // 2  # the PD law moves: not a constant command
    check_against_gym(env, state, ctrls)


@pytest.mark.slow
def test_reset_matches_gymnasium_noise(env):
    """reset(key): qpos0 + U(−s, s), qvel U(−s, s) (hopper, walker) or s·N(0, 1) (halfcheetah): the
    spread over many keys matches Gymnasium's reset_model."""
    qs, vs = jax.jit(jax.vmap(env.reset_qpos_qvel))(jax.random.split(jax.random.PRNGKey(0), 4000))
    g = gym.make(GYM_ID[env.robot]).unwrapped
    ref = []
    for i in range(400):
        g.reset(seed=i)
        ref.append(np.concatenate([g.data.qpos, g.data.qvel]))
    ref = np.array(ref)
    ours = np.concatenate([np.asarray(qs), np.asarray(vs)], 1)
    np.testing.assert_allclose(ours.mean(0), np.concatenate([g.init_qpos, g.init_qvel]), atol=4 * ours.std(0).max() / 60)
    np.testing.assert_allclose(ours.std(0), ref.std(0), rtol=0.2)
    s = g._reset_noise_scale
    bound = s if env.robot != "halfcheetah" else np.inf
    assert np.abs(np.asarray(qs) - g.init_qpos).max() <= s and np.abs(np.asarray(vs)).max() <= bound


def test_episode_limit_is_a_timeout():
    env = MujocoTask("halfcheetah", physics="mujoco", max_steps=7)
    s = env.reset(jax.random.PRNGKey(0))
    _, done, _, outcome = rollout_ctrl(env, s, np.zeros((8, env.nu), np.float32))
    assert np.asarray(done).tolist() == [False] * 6 + [True, True]
    assert int(np.asarray(outcome)[-1]) == 1  # OUTCOME_TIMEOUT (truncation: bootstrap)


def test_ffi_and_callback_are_bit_identical():
    env = MujocoTask("walker2d", physics="mujoco")
    if not env.engine.ffi:
        pytest.skip("the FFI handler is not available here")
    s = env.reset(jax.random.PRNGKey(4))
    ctrls = np.random.default_rng(1).uniform(-1, 1, (50, env.nu)).astype(np.float32)
    a = rollout_ctrl(env, s, ctrls)
    cb = MujocoTask("walker2d", physics="mujoco")
    cb.engine = hp.MujocoPhysics(cb.mj_model, cb.n_sub, data0=cb._data0, ffi=False)
    b = rollout_ctrl(cb, cb.reset(jax.random.PRNGKey(4)), ctrls)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_pd_law():
    """u = clip((K_p (q^d − q) − K_d q̇)/gear, c·ctrlrange), motors of undriven joints 0 (hand-derived)."""
    env = MujocoTask("hopper", physics="mujoco", joints="thigh_joint,foot_joint", kp=300.0, kd=20.0, clip=0.5)
    m = env.mj_model
    qpos = np.asarray(env._data0.qpos, np.float32).copy()
    qvel = np.zeros(m.nv, np.float32)
    qpos[3], qpos[5], qvel[3], qvel[5] = -0.1, 0.2, 0.5, -1.0
    s = env.start_at(qpos, qvel)
    u = np.asarray(env.pd_ctrl(s, jnp.asarray([-0.3, 0.25], jnp.float32)))
    thigh = (300 * (-0.3 + 0.1) - 20 * 0.5) / 200  # -0.35
    foot = (300 * (0.25 - 0.2) - 20 * -1.0) / 200  # 0.175
    np.testing.assert_allclose(u, [thigh, 0.0, foot], rtol=1e-6)
    u = np.asarray(env.pd_ctrl(s, jnp.asarray([-2.0, 2.0], jnp.float32)))
    np.testing.assert_allclose(u, [-0.5, 0.0, 0.5])  # clipped to 0.5 × ctrlrange [-1, 1]
    assert env.q_dim == 2 and np.asarray(env.cp_matrix).argmax(1).tolist() == [2, 4]
    assert env.cd(np.arange(env.obs_dim)).tolist() == [8, 10]


def test_train_step_runs_through_the_registry():
    """build_env("hopper") is the task; step(command) = step_ctrl(pd_ctrl(command)), reward the sum of the terms."""
    env = build_env("hopper", physics="mujoco")
    s = env.reset(jax.random.PRNGKey(0))
    q = jnp.asarray([-0.5, -0.5, 0.1], jnp.float32)
    s1, r, done, obs = jax.jit(env.step)(s, q)
    s2, terms, done2, obs2 = jax.jit(env.step_ctrl)(s, env.pd_ctrl(s, q))
    assert float(r) == pytest.approx(float(sum(terms.values())), abs=1e-6)
    np.testing.assert_allclose(np.asarray(obs), np.asarray(obs2), rtol=1e-6, atol=1e-6)  # two compilations: rounding


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_mjx_one_step_matches_gymnasium(robot):
    """MJX, one control step at a time from Gymnasium's state (rounded to float32) over 500 steps of
    random commands: observations within 1e-3·max(1, |x|), the forward reward within 5e-4, the control
    cost within 1e-6, the healthy reward equal except within 1e-4 of a healthy range's edge."""
    env = MujocoTask(robot, physics="mjx")
    one = jax.jit(lambda q, v, c: env.step_ctrl(env.start_at(q, v), c))
    s = env.reset(jax.random.PRNGKey(1))
    g = gym_env(robot, env.qpos(s), env.qvel(s))
    ctrls = np.random.default_rng(0).uniform(-1, 1, (STEPS, env.nu)).astype(np.float32)
    for i, c in enumerate(ctrls):
        q32, v32 = g.data.qpos.astype(np.float32), g.data.qvel.astype(np.float32)
        g.set_state(q32.astype(np.float64), v32.astype(np.float64))
        _, terms, _, obs = one(q32, v32, c)
        o, _, _, _, info = g.step(c.astype(np.float64))
        np.testing.assert_allclose(np.asarray(obs), o, rtol=1e-3, atol=1e-3, err_msg=f"obs at step {i}")
        assert abs(float(terms["reward_forward"]) - info["reward_forward"]) <= 5e-4, i
        assert abs(float(terms["reward_ctrl"]) - info["reward_ctrl"]) <= 1e-6, i
        if "reward_survive" in terms and float(terms["reward_survive"]) != info["reward_survive"]:
            z, angle = g.data.qpos[1:3]
            edges = [*g._healthy_z_range, *g._healthy_angle_range]
            assert min(abs(z - e) for e in edges[:2]) < 1e-4 or min(abs(angle - e) for e in edges[2:]) < 1e-4, i


def test_state_keeps_each_terms_episode_sum(env):
    """state.terms: each reward term's sum over the episode (what the evaluation reports), reset to 0."""
    s = env.reset(jax.random.PRNGKey(5))
    assert env.reward_terms == tuple(s.terms) and all(float(v) == 0 for v in s.terms.values())
    ctrls = np.random.default_rng(2).uniform(-1, 1, (20, env.nu)).astype(np.float32)

    def f(s, c):
        s, t, _, _ = env.step_ctrl(s, c)
        return s, t

    end, per_step = jax.jit(lambda s, c: jax.lax.scan(f, s, c))(s, jnp.asarray(ctrls))
    for n in env.reward_terms:
        assert float(end.terms[n]) == pytest.approx(float(np.sum(np.asarray(per_step[n], np.float64))), rel=1e-5, abs=1e-6)
