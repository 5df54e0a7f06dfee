"""Tests of the 5-DoF humanoid environment (issue 3; the facts of ``docs/humanoid.md``).

Fast by design: one jitted ``step`` per task (module fixtures), C MuJoCo for pure-kinematics checks,
the LPF tested as a pure function. No timing asserts.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from wfjax.envs import humanoid_model as hm
from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_INVALID, OUTCOME_RUNNING, OUTCOME_TIMEOUT
from wfjax.envs.humanoid import Humanoid, HumanoidState

DT = 0.001

# One worker runs the whole module (``--dist loadgroup``, see run.sh), so that with the session's
# compilation cache (tests/_shared.py) the MJX crawl step that several tests build (~35 s to compile on
# a CPU) is compiled once, not once per test and worker.
pytestmark = pytest.mark.xdist_group("humanoid_env")


def _commit(tree):
    """Hand-built states are left uncommitted, like ``reset``'s (``jax.device_put`` to a device would
    commit them and give the jitted step a second cache entry, i.e. a second compilation)."""
    return tree


ENGINES = ["mujoco", "mjx"]  # the crawl-env tests run on both physics engines (issue 12); the default
# run compiles one MJX step (crawl). The MJX twins of the jump tests, of the batched test and of the
# jump-script agreement run with ``-m slow``: the rewards, termination and batching they check are
# written once for both engines (envs/humanoid.py) and run on C MuJoCo by default.
SLOW_MJX = pytest.param("mjx", marks=pytest.mark.slow)


@pytest.fixture(scope="module", params=ENGINES)
def crawl(request):
    env = Humanoid(task="crawl", physics_dt=DT, physics=request.param)
    return env, jax.jit(env.step)


@pytest.fixture(scope="module", params=["mujoco", SLOW_MJX])
def jump(request):
    env = Humanoid(task="jump", physics_dt=DT, physics=request.param)
    return env, jax.jit(env.step)


def _with_flags(env, state, links, steps=1):
    """State whose filtered contact flags of ``links`` are on (LPF output 1), others off."""
    s2 = np.zeros(hm.N_LINKS, np.float32)
    s2[list(links)] = 1.0
    return _commit(
        state.replace(
            lpf_s1=jnp.zeros(hm.N_LINKS, jnp.float32),
            lpf_s2=jnp.asarray(s2),
            steps=jnp.asarray(steps, jnp.int32),
        )
    )


def _airborne(env, state, vx=0.0, vy=0.0, dz=0.05):
    """Robot lifted by dz and given a torso velocity: no floor contact during one control step."""
    qpos = np.asarray(env.qpos(state), np.float64).copy()
    qpos[2] += dz
    qvel = np.zeros_like(np.asarray(env.qvel(state), np.float64))
    qvel[0], qvel[1] = vx, vy
    return _commit(state.replace(phys=env.engine.with_qpos_qvel(state.phys, qpos, qvel)))


# ---------------------------------------------------------------- model


def test_model_loads_in_mujoco_and_mjx():
    m = hm.load_mj_model(hm.PhysicsConfig(physics_dt=DT))
    assert (m.nbody, m.njnt, m.nu, m.nq, m.nv) == (19, 18, 17, 24, 23)
    mm = mjx.put_model(m)
    d = mjx.make_data(mm)
    assert d.qpos.shape == (24,)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_total_mass_and_standing_geometry():
    m = hm.load_mj_model(hm.PhysicsConfig(physics_dt=DT))
    assert math.isclose(float(m.body_mass.sum()), 1.2, rel_tol=1e-6)
    assert math.isclose(float(m.body_mass[1]), 0.356253, rel_tol=1e-4)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    # world z of every link COM at init (docs/humanoid.md#links), in mm
    z_ref = [242.095, 308.37, 273.17, 243.42, 177.535, 273.17, 243.42, 177.535, 185.905, 135.525,
             77.79, 33.33, 14.26, 185.905, 135.525, 77.79, 33.33, 14.26]
    np.testing.assert_allclose(d.xipos[1:, 2] * 1000, z_ref, atol=1e-3)


def test_sign_convention_positive_shoulder_swings_arm_forward_and_up():
    """+J1 target: the left forearm moves to +x and up (docs/humanoid.md#sign-convention), knees flex with negative angles."""
    m = hm.load_mj_model(hm.PhysicsConfig(physics_dt=DT))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    x0 = d.xipos[m.body("L4").id].copy()
    a = hm.coupling_matrix()
    d.ctrl[:] = a @ np.array([1.0, 0, 0, 0, 0], np.float32)
    for _ in range(300):
        mujoco.mj_step(m, d)
    x1 = d.xipos[m.body("L4").id]
    assert d.qpos[m.jnt_qposadr[m.joint("J1").id]] > 0.5
    assert x1[0] > x0[0] + 0.03 and x1[2] > x0[2] + 0.01
    # both sides follow the shared command (coupling)
    assert abs(d.qpos[m.jnt_qposadr[m.joint("J4").id]] - d.qpos[m.jnt_qposadr[m.joint("J1").id]]) < 0.05
    lo, hi = m.jnt_range[m.joint("J9").id]
    assert lo == pytest.approx(-0.78 * math.pi) and hi == pytest.approx(math.pi / 18)


def test_coupling_matrix():
    a = hm.coupling_matrix()
    assert a.shape == (17, 5) and set(np.unique(a)) == {0.0, 1.0}
    for k, (jl, jr) in enumerate([(1, 4), (3, 6), (8, 13), (9, 14), (10, 15)]):
        assert a[jl, k] == 1 and a[jr, k] == 1 and a[:, k].sum() == 2
    held = [0, 2, 5, 7, 11, 12, 16]
    assert np.all(a[held] == 0)


def test_interface_attributes(crawl):
    env, _ = crawl
    assert (env.obs_dim, env.q_dim, env.control_dt) == (21, 5, 0.005)
    assert env.max_steps == 4000 and Humanoid(task="jump", physics_dt=0.005).max_steps == 1000
    env.share_cores(1)  # both engines fit their host threads to a run's mesh (MJX: nothing to do)
    from wfjax.envs import usable_cores

    assert env.physics == "mjx" or env.engine.threads == usable_cores()  # one Batch: every core
    x = jnp.arange(21.0)
    np.testing.assert_array_equal(env.cp(x), x[5:10])
    np.testing.assert_array_equal(env.cd(x), x[16:21])
    np.testing.assert_array_equal(env.cp_matrix @ x, env.cp(x))
    assert env.cp_matrix.shape == (5, 21)
    with pytest.raises(ValueError):
        Humanoid(physics_dt=0.003)


# ---------------------------------------------------------------- dynamics


@pytest.mark.slow
def test_standing_with_zero_targets_stays_upright_3s(crawl):
    env, step = crawl
    s = env.reset(jax.random.PRNGKey(0))
    x0 = env.observe(s)
    for _ in range(600):
        s, r, done, x = step(s, jnp.zeros(5, jnp.float32))
    assert step._cache_size() == 1  # compiled once (reset and step states share one signature)
    assert not bool(done)
    assert abs(float(x[0]) - float(x0[0])) < 2e-3  # torso height
    assert float(x[1]) > 0.999  # quaternion w: upright
    assert np.all(np.abs(np.asarray(x[5:10])) < 0.02)
    c = np.asarray(s.contact)
    assert c[12] and c[17] and not c[:12].any() and not c[13:17].any()  # only the feet touch


def _script(t):
    return np.array(
        [1.5 * np.sin(3 * t), np.sin(4 * t), 0.3 * np.sin(2 * t), -0.6 + 0.3 * np.sin(3 * t),
         0.3 * np.sin(5 * t)], np.float32)


@pytest.mark.slow
def test_mjx_matches_c_mujoco_over_half_a_second():
    env = Humanoid(task="crawl", physics_dt=DT, physics="mjx")
    step = jax.jit(env.step)
    m = env.mj_model
    s = env.reset(jax.random.PRNGKey(0))
    for _ in range(40):  # settle 0.2 s in MJX (the feet start exactly at dist = 0, a borderline contact)
        s, _, _, _ = step(s, jnp.zeros(5, jnp.float32))
    d = mujoco.MjData(m)  # copy the settled MJX state into C MuJoCo (float64)
    d.qpos[:] = np.asarray(s.phys.qpos)
    d.qvel[:] = np.asarray(s.phys.qvel)
    d.qacc_warmstart[:] = np.asarray(s.phys.qacc_warmstart)
    a = hm.coupling_matrix()
    worst = swing = 0.0
    j1 = m.jnt_qposadr[m.joint("J1").id]
    for k in range(100):  # 0.5 s
        u = _script(k * env.control_dt)
        d.ctrl[:] = a @ u
        for _ in range(env.n_sub):
            mujoco.mj_step(m, d)
        s, _, _, _ = step(s, jnp.asarray(u))
        worst = max(worst, float(np.max(np.abs(np.asarray(s.phys.qpos) - d.qpos))))
        swing = max(swing, abs(float(d.qpos[j1])))
    assert worst < 1e-2, worst  # rad / m (measured ≈1e-3)
    assert swing > 0.5  # the scripted motion really moved the arms (measured 0.87 rad)


# ---------------------------------------------------------------- contact LPF


def _run_lpf(raw, h):
    a = hm.lpf_coeff(h)
    s1 = s2 = jnp.zeros(())
    out = []
    for x in raw:
        s1, s2 = hm.lpf_update(s1, s2, jnp.float32(x), a)
        out.append(float(s2))
    return np.array(out)


def test_lpf_short_touch_ignored_and_release_delay():
    h = DT
    n2ms = int(round(0.002 / h))
    y = _run_lpf([1.0] * n2ms + [0.0] * 100, h)
    assert np.all(y <= hm.LPF_THRESHOLD)  # a 2 ms touch is never seen
    n_on = int(round(1.0 / h))
    y = _run_lpf([1.0] * n_on + [0.0] * int(0.1 / h), h)
    assert y[n_on - 1] > 0.99
    off = y[n_on:]
    release = (np.argmax(off <= hm.LPF_THRESHOLD) + 1) * h
    assert 0.033 <= release <= 0.043, release  # ≈38 ms (docs/humanoid.md#contact-filter)


def test_lpf_reference_step_constants():
    assert hm.lpf_coeff(0.0002) == pytest.approx(0.012488, abs=1e-6)
    u1, u2 = hm.lpf_warm_unit(0.0002)
    assert u2 == pytest.approx(1.0, abs=1e-3)


@pytest.mark.slow
def test_warm_start_feet_in_contact_from_the_first_step(crawl):
    env, step = crawl
    s, _, _, _ = step(env.reset(jax.random.PRNGKey(0)), jnp.zeros(5, jnp.float32))
    c = np.asarray(s.contact)
    assert c[12] and c[17] and c.sum() == 2


# ---------------------------------------------------------------- crawl rewards / termination


def test_crawl_velocity_reward_per_second(crawl):
    env, step = crawl
    s0 = _with_flags(env, env.reset(jax.random.PRNGKey(0)), [])
    _, r, _, _ = step(_airborne(env, s0, vx=1.0), jnp.zeros(5, jnp.float32))
    assert float(r) == pytest.approx(50.0 * 1.0 * 0.005, rel=0.05)
    _, r, _, _ = step(_airborne(env, s0, vy=1.0), jnp.zeros(5, jnp.float32))
    assert float(r) == pytest.approx(-500.0 * 1.0 * 0.005, rel=0.05)


def test_crawl_fall_penalty_once_per_action_and_rearm(crawl):
    env, step = crawl
    u = jnp.zeros(5, jnp.float32)
    s = _with_flags(env, env.reset(jax.random.PRNGKey(0)), [0, 12, 17])
    s, r1, done, _ = step(s, u)
    assert float(r1) == pytest.approx(-4.0, abs=0.05) and not bool(done)
    s, r2, _, _ = step(s, u)
    assert abs(float(r2)) < 0.05  # still touching, same action: no second penalty
    s = env.start_action(s)
    s, r3, _, _ = step(s, u)
    assert float(r3) == pytest.approx(-4.0, abs=0.05)
    assert float(s.reward_sum) == pytest.approx(-8.0, abs=0.1)
    # the per-term episode sums: the penalty alone is exactly -8; the terms add up to the episode's sum
    assert env.reward_terms == ("velocity", "fall") and float(s.terms["fall"]) == -8.0
    assert float(s.terms["velocity"] + s.terms["fall"]) == pytest.approx(float(s.reward_sum), abs=1e-5)


def test_a_task_object_of_ones_own_drives_the_humanoid():
    """A humanoid task defined outside the package (wfjax.envs.humanoid_tasks' form): its terms are
    summed in its order, its termination ends the episode (failure), its state is kept."""
    from wfjax.envs.base import OUTCOME_FAILURE as FAIL

    class Stand:
        name, max_time, reward_terms = "stand", 1.0, ("height", "bonus")

        def initial(self):
            return {"n": jnp.int32(0)}

        def terms(self, state, contact, sub, h):
            return {"height": 10.0 * sub.z * h, "bonus": jnp.float32(0.001)}, {"n": state["n"] + 1}

        def ends(self, state, reward_sum):
            return state["n"] >= 3 * n_sub  # after three control steps

        def start_action(self, state, done):
            return state

    env = Humanoid(task=Stand(), physics_dt=DT, physics="mujoco")
    n_sub = env.n_sub
    assert env.task == "stand" and env.name == "humanoid_stand" and env.max_steps == 200
    step = jax.jit(env.step)
    s = env.reset(jax.random.PRNGKey(0))
    for k in range(3):
        s, r, done, _ = step(s, jnp.zeros(5, jnp.float32))
        assert bool(done) == (k == 2)
    assert int(s.task["n"]) == 3 * n_sub and int(s.outcome) == FAIL and bool(s.terminal)
    assert float(s.terms["bonus"]) == pytest.approx(0.001 * 3 * n_sub, rel=1e-5)
    z = hm.INIT_Z  # standing still: 10·z per second over 15 ms
    assert float(s.terms["height"]) == pytest.approx(10.0 * z * 3 * env.control_dt, rel=0.01)
    assert float(s.reward_sum) == pytest.approx(float(s.terms["height"] + s.terms["bonus"]), abs=1e-6)


def test_crawl_reward_floor_ends_in_failure_and_done_is_sticky(crawl):
    env, step = crawl
    u = jnp.zeros(5, jnp.float32)
    s = _with_flags(env, env.reset(jax.random.PRNGKey(0)), [1, 12, 17])  # head touches
    s = _commit(s.replace(reward_sum=jnp.float32(-37.0)))
    s, r, done, _ = step(s, u)
    assert bool(done) and bool(s.terminal) and int(s.outcome) == OUTCOME_FAILURE
    # stepping on after done (trainer keeps the action running): no new penalty, flags unchanged
    s = env.start_action(s)  # does not re-arm after the end
    s, r, done, _ = step(s, u)
    assert bool(done) and int(s.outcome) == OUTCOME_FAILURE and abs(float(r)) < 0.05


def test_crawl_timeout_is_not_terminal(crawl):
    env, step = crawl
    s = env.reset(jax.random.PRNGKey(0))
    s = _commit(s.replace(steps=jnp.int32(env.max_steps - 1)))
    s, _, done, _ = step(s, jnp.zeros(5, jnp.float32))
    assert bool(done) and not bool(s.terminal) and int(s.outcome) == OUTCOME_TIMEOUT
    s, _, done, _ = step(s, jnp.zeros(5, jnp.float32))
    assert bool(done) and int(s.outcome) == OUTCOME_TIMEOUT


# ---------------------------------------------------------------- jump rewards / termination


def test_jump_height_reward_only_when_airborne(jump):
    env, step = jump
    s0 = _with_flags(env, env.reset(jax.random.PRNGKey(0)), [])
    s_air = _airborne(env, s0, dz=0.05)
    z = float(env.qpos(s_air)[2])
    s, r, done, _ = step(s_air, jnp.zeros(5, jnp.float32))
    assert float(r) == pytest.approx(50.0 * z * 0.005, rel=0.05) and not bool(done)
    # feet on the floor: no height reward, no penalty
    s = _with_flags(env, env.reset(jax.random.PRNGKey(0)), [12, 17])
    s, r, done, _ = step(s, jnp.zeros(5, jnp.float32))
    assert abs(float(r)) < 1e-6 and not bool(done)


@pytest.mark.parametrize("links,penalty", [([0], -2.0), ([1, 12], -2.0), ([4], -1.0), ([11, 12], -1.0)])
def test_jump_falls_end_the_episode_once(jump, links, penalty):
    env, step = jump
    u = jnp.zeros(5, jnp.float32)
    s = _with_flags(env, env.reset(jax.random.PRNGKey(0)), links)
    s, r, done, _ = step(s, u)
    assert float(r) == pytest.approx(penalty, abs=1e-3)
    assert bool(done) and bool(s.terminal) and int(s.outcome) == OUTCOME_FAILURE
    s = env.start_action(s)
    s, r, done, _ = step(s, u)
    assert float(r) > -1e-3 and bool(done)  # not emitted twice in the episode


def test_jump_timeout(jump):
    env, step = jump
    s = _commit(env.reset(jax.random.PRNGKey(0)).replace(steps=jnp.int32(env.max_steps - 1)))
    s, _, done, _ = step(s, jnp.zeros(5, jnp.float32))
    assert bool(done) and not bool(s.terminal) and int(s.outcome) == OUTCOME_TIMEOUT


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("cmd", [np.zeros(4, np.float32), np.zeros((1, 5), np.float32), np.zeros(5, np.int32)])
def test_bad_command_fails_at_trace_time(crawl, cmd):
    env, _ = crawl
    s = env.reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match=r"\(5,\).*float"):
        jax.eval_shape(env.step, s, jnp.asarray(cmd))


def test_nan_command_ends_episode_invalid_with_finite_outputs(crawl):
    env, step = crawl
    s = env.reset(jax.random.PRNGKey(0))
    s, r, done, x = step(s, jnp.full(5, jnp.nan, jnp.float32))
    assert bool(s.invalid) and bool(done) and int(s.outcome) == OUTCOME_INVALID
    assert np.isfinite(float(r)) and np.all(np.isfinite(np.asarray(x)))
    s, r, done, x = step(s, jnp.zeros(5, jnp.float32))  # stays invalid, stays finite
    assert bool(s.invalid) and bool(done) and np.all(np.isfinite(np.asarray(x))) and float(r) == 0.0


@pytest.mark.parametrize("physics", ["mujoco", SLOW_MJX])
def test_vmap_batch_isolates_invalid_learner(physics):
    env = Humanoid(task="crawl", physics_dt=DT, physics=physics)
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    states = jax.vmap(env.reset)(keys)
    cmds = jnp.zeros((3, 5), jnp.float32).at[1].set(jnp.nan)
    bstep = jax.jit(jax.vmap(env.step))
    states, r, done, x = bstep(states, cmds)
    np.testing.assert_array_equal(np.asarray(states.invalid), [False, True, False])
    np.testing.assert_array_equal(np.asarray(states.outcome), [OUTCOME_RUNNING, OUTCOME_INVALID, OUTCOME_RUNNING])
    assert np.all(np.isfinite(np.asarray(x))) and np.all(np.isfinite(np.asarray(r)))
    assert x.dtype == jnp.float32 and x.shape == (3, 21)
    assert isinstance(states, HumanoidState)



# ---------------------------------------------------------------- the two physics engines (issue 12)


def _crawl_script(t):
    """Crawl-like: arms and legs paddle in antiphase."""
    s = np.sin(2 * np.pi * 2.0 * t)
    return np.array([1.2 * s, -0.9 - 0.5 * s, -0.8 * s, -1.0 + 0.6 * s, 0.4 * s], np.float32)


def _jump_script(t):
    """Jump-like: crouch for 0.25 s, then extend every joint at once."""
    if t < 0.25:
        return np.array([0.5, -1.2, -1.2, 2.0, -0.9], np.float32)
    return np.array([-1.5, 0.0, 0.3, -0.2, 0.6], np.float32)


@pytest.mark.parametrize("task,script", [("crawl", _crawl_script), pytest.param("jump", _jump_script, marks=pytest.mark.slow)],
                         ids=["crawl", "jump"])
def test_engines_agree_over_half_a_second(task, script):
    """Same state, same command sequence: C MuJoCo and MJX stay within the MJX-vs-C tolerance over
    0.5 s, and give the same rewards and contact flags where the trajectories agree."""
    traj = {}
    for physics in ENGINES:
        env = Humanoid(task=task, physics_dt=DT, physics=physics)
        step = jax.jit(env.step)
        s = env.reset(jax.random.PRNGKey(0))
        qs, rs, cs = [], [], []
        for k in range(100):
            s, r, _, _ = step(s, jnp.asarray(script(k * env.control_dt)))
            qs.append(np.asarray(env.qpos(s)))
            rs.append(float(r))
            cs.append(np.asarray(s.contact))
        traj[physics] = np.array(qs), np.array(rs), np.array(cs)
    (q_c, r_c, c_c), (q_x, r_x, c_x) = traj["mujoco"], traj["mjx"]
    assert np.max(np.abs(q_c - q_x)) < 1e-2  # rad / m, as the MJX-vs-C test
    assert np.max(np.abs(q_c[:, 7:] - q_c[0, 7:])) > 0.5  # the script really moved the joints
    assert np.mean(c_c == c_x) > 0.99
    np.testing.assert_allclose(r_c.sum(), r_x.sum(), atol=0.05 * max(1.0, abs(r_x.sum())))


def test_robot_dropped_on_its_head_ends_the_jump_with_minus_two(jump):
    """Real contacts, not hand-set flags: upside down 5 cm above the floor, the head lands first."""
    env, step = jump
    s = env.reset(jax.random.PRNGKey(0))
    qpos = np.asarray(env.qpos(s), np.float64).copy()
    qpos[2] = 0.30
    qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # 180° about x: head down
    s = s.replace(phys=env.engine.with_qpos_qvel(s.phys, qpos, np.zeros(env.mj_model.nv)),
                  lpf_s1=jnp.zeros(hm.N_LINKS, jnp.float32), lpf_s2=jnp.zeros(hm.N_LINKS, jnp.float32),
                  steps=jnp.int32(1))
    rewards, u = [], jnp.zeros(5, jnp.float32)
    for _ in range(200):
        s, r, done, _ = step(s, u)
        rewards.append(float(r))
        if bool(done):
            break
    assert bool(done) and bool(s.terminal) and int(s.outcome) == OUTCOME_FAILURE and bool(s.task["head_hit"])
    assert all(r >= 0.0 for r in rewards[:-1])  # height reward while falling
    z_max_reward = 50.0 * 0.3 * env.control_dt  # 50·z per second, z ≤ 0.3 m
    last_limb = -1.0 if bool(s.task["limb_hit"]) else 0.0
    assert -2.0 + last_limb - 1e-4 <= rewards[-1] <= -2.0 + last_limb + z_max_reward
    assert len(rewards) > 10  # it fell for a while before the head touched


def test_physics_auto_picks_c_mujoco_on_the_cpu_and_bad_values_are_one_line():
    from wfjax.envs import humanoid_physics as hp

    assert jax.default_backend() == "cpu" and hp.resolve_physics("auto") == "mujoco"
    with pytest.raises(ValueError, match="physics must be one of auto, mujoco, mjx"):
        hp.resolve_physics("ode")
    with pytest.raises(ValueError, match="physics_threads"):
        Humanoid(task="jump", physics="mujoco", physics_threads=-1)


def test_c_state_round_trips_bit_exactly_and_threads_do_not_change_results():
    """The C state travels through the carry as uint32 words without loss, and 1 or 2 worker threads
    give bit-identical trajectories (mujoco.batch is deterministic at any thread count)."""
    out = {}
    for threads in (1, 2):
        env = Humanoid(task="crawl", physics="mujoco", physics_threads=threads)
        keys = jax.random.split(jax.random.PRNGKey(0), 3)
        s = jax.vmap(env.reset)(keys)
        step = jax.jit(jax.vmap(env.step))
        for k in range(30):
            u = jnp.stack([jnp.asarray(_crawl_script(k * 0.005 + 0.1 * i)) for i in range(3)])
            s, _, _, _ = step(s, u)
        out[threads] = np.asarray(s.phys.words)
        row = env.engine.row(jax.tree.map(lambda a: a[0], s.phys))
        np.testing.assert_array_equal(row[1:1 + env.mj_model.nq].astype(np.float32), np.asarray(s.phys.qpos[0]))
    np.testing.assert_array_equal(out[1], out[2])


def test_ffi_handler_and_callback_are_bit_identical():
    """The XLA FFI handler (the CPU default) and the pure_callback path (its fallback, and the path
    under a GPU backend) run the same C calls: identical states, rewards and flags, also at an
    invalid (NaN) command."""
    from wfjax.envs import mj_ffi

    if not mj_ffi.available():
        pytest.skip("no C++ compiler: the FFI handler cannot be built here")
    env = Humanoid(task="jump", physics="mujoco")
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    out = {}
    for ffi in (True, False):
        env.engine.ffi = ffi
        s = jax.vmap(env.reset)(keys)
        step = jax.jit(jax.vmap(env.step))
        rewards = []
        for k in range(40):
            u = jnp.stack([jnp.asarray(_jump_script(k * 0.01 + 0.1 * i)) for i in range(3)])
            u = u.at[2].set(jnp.nan) if k == 30 else u
            s, r, _, _ = step(s, u)
            rewards.append(np.asarray(r))
        out[ffi] = np.asarray(s.phys.words), np.array(rewards), np.asarray(s.invalid)
    for a, b in zip(out[True], out[False]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(out[True][2], [False, False, True])


def test_ffi_step_names_its_model_by_content_not_by_address():
    """The FFI handler's model attribute is a hash of the model's MJB bytes: two envs whose models
    were loaded apart lower to the same program (so JAX's persistent compilation cache serves it to
    the next process; with the address it missed every time) and step alike; a changed model gets
    another key."""
    import copy

    from wfjax.envs import mj_ffi

    if not mj_ffi.available():
        pytest.skip("no C++ compiler: the FFI handler cannot be built here")
    a, b = Humanoid(task="jump", physics="mujoco"), Humanoid(task="jump", physics="mujoco")
    assert a.engine.ffi and b.engine.ffi and a.engine.model._address != b.engine.model._address
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    u = jnp.stack([jnp.asarray(_jump_script(0.1 * i)) for i in range(2)])

    def lowered_and_stepped(env):
        s = jax.vmap(env.reset)(keys)
        step = jax.jit(jax.vmap(env.step))
        return step.lower(s, u).as_text(), np.asarray(step(s, u)[0].phys.words)

    (text_a, words_a), (text_b, words_b) = lowered_and_stepped(a), lowered_and_stepped(b)
    assert f"model = {mj_ffi.model_key(a.engine.model)}" in text_a
    assert text_a == text_b
    np.testing.assert_array_equal(words_a, words_b)
    other = copy.deepcopy(a.engine.model)
    other.opt.timestep *= 2
    assert mj_ffi.model_key(other) != mj_ffi.model_key(a.engine.model) == mj_ffi.model_key(b.engine.model)


def test_free_joint_linear_velocity_is_the_torso_com_world_velocity():
    """The crawl reward's vx (docs/humanoid.md#crawl: L0 COM, world frame) is qvel[0] of the free joint: MuJoCo gives
    the world velocity of the body frame origin, and L0's origin is its COM. Hand-derived check with a
    spinning torso: a finite difference of the COM position equals qvel[0:3]; an off-COM point would
    add ω × r."""
    m = hm.load_mj_model(hm.PhysicsConfig())
    d = hm.standing_data(m)
    d.qpos[2] += 0.5
    d.qvel[:6] = [0.3, -0.2, 0.1, 1.0, 2.0, -1.5]
    mujoco.mj_forward(m, d)
    np.testing.assert_array_equal(d.xipos[1], d.xpos[1])  # L0: COM = frame origin
    h = 1e-7
    q = d.qpos.copy()
    mujoco.mj_integratePos(m, q, d.qvel, h)
    d2 = mujoco.MjData(m)
    d2.qpos[:] = q
    mujoco.mj_kinematics(m, d2)
    np.testing.assert_allclose((d2.xipos[1] - d.xipos[1]) / h, [0.3, -0.2, 0.1], atol=1e-5)


def test_contact_options_reach_every_contact_and_large_friction_needs_the_elliptic_cone():
    """friction / solref go to every geom and explicit pair; collide_all drops the pair list and lets
    the link geoms collide (parent-child filter = ODE's jointed-pair exclusion); with μ = 10 the
    pyramidal cone cannot hold the standing robot up (it sinks ~0.2 m in 1 s), the elliptic can."""
    cfg = hm.PhysicsConfig(friction=10.0, contact_timeconst=0.002, contact_dampratio=0.8)
    m = hm.load_mj_model(cfg)
    assert m.npair == 11
    np.testing.assert_array_equal(m.geom_friction[:, 0], 10.0)
    np.testing.assert_array_equal(m.pair_friction[:, 0], 10.0)
    np.testing.assert_allclose(m.pair_solref, [[0.002, 0.8]] * 11)
    np.testing.assert_allclose(m.geom_solref, [[0.002, 0.8]] * m.ngeom)
    m_all = hm.load_mj_model(hm.PhysicsConfig(collide_all=True))
    assert m_all.npair == 0 and (m_all.geom_conaffinity == 1).all()
    d = hm.standing_data(m_all)
    assert {m_all.geom(c.geom1).name for c in d.contact[:d.ncon]} == {"floor"}  # no overlap at the start

    def sink(**kw):
        c = hm.PhysicsConfig(**kw)
        mm = hm.load_mj_model(c)
        dd = hm.standing_data(mm)
        for _ in range(int(1.0 / c.dt)):
            mujoco.mj_step(mm, dd)
        return hm.INIT_Z - dd.qpos[2]

    assert sink(friction=10.0, cone="pyramidal") > 0.1
    assert sink(friction=100.0, cone="elliptic") < 1e-4
    with pytest.raises(ValueError, match="cone must be"):
        hm.load_mj_model(hm.PhysicsConfig(cone="round"))


def test_a_contact_time_constant_below_two_physics_steps_is_refused_as_mujoco_ignores_it():
    """MuJoCo's refsafe replaces solref[0] < 2 timesteps by 2 timesteps: such a value would change
    nothing (the same trajectory bit for bit), so ``contact_timeconst`` refuses it."""
    m = hm.load_mj_model(hm.PhysicsConfig(contact_timeconst=0.002))
    tiny = hm.load_mj_model(hm.PhysicsConfig(contact_timeconst=0.002))
    tiny.geom_solref[:, 0] = tiny.pair_solref[:, 0] = 1e-6

    def qpos(model):
        d = hm.standing_data(model)
        d.qpos[2] += 0.01  # a drop onto the floor: the contacts' stiffness acts
        for _ in range(200):
            mujoco.mj_step(model, d)
        return d.qpos.copy()

    np.testing.assert_array_equal(qpos(tiny), qpos(m))
    with pytest.raises(ValueError, match=r"contact_timeconst must be >= 2 × physics_dt = 0.002 s .* got 0.0019"):
        hm.load_mj_model(hm.PhysicsConfig(contact_timeconst=0.0019))


def test_ffi_library_is_loaded_and_registered_once_under_concurrent_first_use(monkeypatch):
    """Tracing threads (the map roll-out compiles in the background) may be the first to need the
    handler: eight threads starting together load the library and register its target once."""
    import threading
    import time

    from wfjax.envs import mj_ffi

    if not mj_ffi.available():
        pytest.skip("no C++ compiler: the FFI handler cannot be built here")
    registered = []

    def slow_register(*args, **kwargs):  # widens the window in which an unguarded cache lets a second caller in
        time.sleep(0.05)
        registered.append(args[0])

    monkeypatch.setattr(jax.ffi, "register_ffi_target", slow_register)
    mj_ffi._load_library.cache_clear()
    start = threading.Barrier(8)
    libs = []

    def first_use():
        start.wait()
        libs.append(mj_ffi._library())

    threads = [threading.Thread(target=first_use) for _ in range(8)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert registered == [mj_ffi.TARGET] and len(libs) == 8 and len({id(x) for x in libs}) == 1
    finally:
        mj_ffi._load_library.cache_clear()  # the next use registers the real target again (XLA keeps the first)
