"""Peng's Q(λ) (eq. 1), the gradient clip (eq. 17), Boltzmann selection (eq. 18) and the schedules."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wfjax.core import learner
from wfjax.core.learner import LearnerConfig
from wfjax.core.wirefit import Wires

FAST = settings(max_examples=50, deadline=None)


# ----------------------------------------------------------------------------------------------
# One Q(λ) update, by hand


def test_q_lambda_update_hand_computed():
    """θ = (1, −2, 0.5), Tr = (0.2, 0, −0.4), ∇Q = (0.5, 1, 0), Q(x,u) = 0.8, V(x) = 1, R = 0.3,
    V(x') = 2, α = 0.5, γ = 0.9, λ = 0.8:
      target = 0.3 + 0.9·2 = 2.1;  e = 2.1 − 1 = 1.1;  e' = 2.1 − 0.8 = 1.3
      θ' = θ + 0.5·(1.1·Tr + 1.3·∇Q) = (1 + 0.5·(0.22 + 0.65), −2 + 0.5·1.3, 0.5 + 0.5·(−0.44))
         = (1.435, −1.35, 0.28)
      Tr' = γλ(Tr + ∇Q) = 0.72·(0.7, 1.0, −0.4) = (0.504, 0.72, −0.288)
    """
    cfg = LearnerConfig(gamma=0.9, lam=0.8)
    theta = jnp.array([1.0, -2.0, 0.5])
    trace = jnp.array([0.2, 0.0, -0.4])
    grad = jnp.array([0.5, 1.0, 0.0])
    th1, tr1, td = learner.q_lambda_update(theta, trace, grad, q_sa=0.8, v_s=1.0, reward=0.3, v_next=2.0,
                                           alpha=0.5, cfg=cfg)
    np.testing.assert_allclose(np.asarray(th1), [1.435, -1.35, 0.28], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(tr1), [0.504, 0.72, -0.288], rtol=1e-6)
    assert float(td) == pytest.approx(1.3, rel=1e-6)
    # terminal bootstrap V(x') = 0: target = R = 0.3, e = −0.7, e' = −0.5
    th2, tr2, td2 = learner.q_lambda_update(theta, trace, grad, 0.8, 1.0, 0.3, 0.0, 0.5, cfg)
    np.testing.assert_allclose(np.asarray(th2), [1 + 0.5 * (-0.14 - 0.25), -2 + 0.5 * (-0.5), 0.5 + 0.5 * 0.28],
                               rtol=1e-6)
    np.testing.assert_allclose(np.asarray(tr2), np.asarray(tr1), rtol=1e-6)  # trace does not depend on the TD
    assert float(td2) == pytest.approx(-0.5, rel=1e-6)


def test_q_lambda_update_replacing_trace():
    """With trace_max = 0.6 the new trace (0.504, 0.72, −0.288) is clipped from above only."""
    cfg = LearnerConfig(gamma=0.9, lam=0.8, trace_max=0.6)
    th, tr, _ = learner.q_lambda_update(jnp.array([1.0, -2.0, 0.5]), jnp.array([0.2, 0.0, -0.4]),
                                        jnp.array([0.5, 1.0, 0.0]), 0.8, 1.0, 0.3, 2.0, 0.5, cfg)
    np.testing.assert_allclose(np.asarray(tr), [0.504, 0.6, -0.288], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(th), [1.435, -1.35, 0.28], rtol=1e-6)  # θ uses the old trace
    # DCOB's replacing trace: a one-hot gradient repeated forever saturates at trace_max = 1
    cfg = LearnerConfig(gamma=0.9, lam=0.9, trace_max=1.0)
    tr = jnp.zeros(2)
    for _ in range(50):
        _, tr, _ = learner.q_lambda_update(jnp.zeros(2), tr, jnp.array([1.0, 0.0]), 0.0, 0.0, 0.0, 0.0, 0.1, cfg)
    assert float(tr[0]) == pytest.approx(1.0) and float(tr[1]) == 0.0
    # with accumulating traces it converges to γλ/(1−γλ) = 0.81/0.19 instead
    cfg = LearnerConfig(gamma=0.9, lam=0.9)
    tr = jnp.zeros(2)
    for _ in range(300):
        _, tr, _ = learner.q_lambda_update(jnp.zeros(2), tr, jnp.array([1.0, 0.0]), 0.0, 0.0, 0.0, 0.0, 0.1, cfg)
    assert float(tr[0]) == pytest.approx(0.81 / 0.19, rel=1e-4)


def test_q_lambda_update_pytree():
    """Wire-fitting parameters (θ, U): every leaf follows eq. (1d)-(1e)."""
    cfg = LearnerConfig(gamma=0.5, lam=0.5)
    params = Wires(jnp.array([[1.0, 2.0]]), jnp.array([[0.1]]))
    trace = Wires(jnp.array([[1.0, 0.0]]), jnp.array([[-1.0]]))
    grad = Wires(jnp.array([[0.0, 1.0]]), jnp.array([[2.0]]))
    # target = 1 + 0.5·1 = 1.5; e = 1.5 − 1 = 0.5; e' = 1.5 − 0.5 = 1.0; α = 0.1
    p1, t1, td = learner.q_lambda_update(params, trace, grad, 0.5, 1.0, 1.0, 1.0, 0.1, cfg)
    np.testing.assert_allclose(np.asarray(p1.theta), [[1.0 + 0.1 * 0.5, 2.0 + 0.1 * 1.0]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(p1.U), [[0.1 + 0.1 * (-0.5 + 2.0)]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(t1.theta), [[0.25, 0.25]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(t1.U), [[0.25]], rtol=1e-6)
    assert float(td) == pytest.approx(1.0)


@given(seed=st.integers(0, 2**31 - 1))
@FAST
def test_q_lambda_update_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    n = 5
    th, tr, g = (rng.normal(size=n) for _ in range(3))
    q_sa, v_s, R, v1 = rng.normal(size=4)
    alpha, gamma, lam = rng.uniform(0.01, 1.0), rng.uniform(0.0, 0.99), rng.uniform(0.0, 1.0)
    cfg = LearnerConfig(gamma=gamma, lam=lam)
    with jax.enable_x64(True):
        th1, tr1, td = learner.q_lambda_update(jnp.asarray(th), jnp.asarray(tr), jnp.asarray(g), q_sa, v_s, R, v1,
                                               alpha, cfg)
    tgt = R + gamma * v1
    np.testing.assert_allclose(np.asarray(th1), th + alpha * ((tgt - v_s) * tr + (tgt - q_sa) * g), rtol=1e-10,
                               atol=1e-12)
    np.testing.assert_allclose(np.asarray(tr1), gamma * lam * (tr + g), rtol=1e-10, atol=1e-12)
    assert float(td) == pytest.approx(tgt - q_sa, rel=1e-10, abs=1e-12)


# ----------------------------------------------------------------------------------------------
# Gradient clip, eq. (17)


def clipped(g, max_norm):
    """∇_θ Q scaled by :func:`learner.clip_scale` of its global norm, as the training loop does."""
    norm = jnp.sqrt(sum(jnp.sum(x * x) for x in jax.tree.leaves(g)))
    return jax.tree.map(lambda x: x * learner.clip_scale(norm, max_norm), g)


@given(seed=st.integers(0, 2**31 - 1), max_norm=st.floats(0.01, 10.0), scale=st.floats(0.0, 20.0))
@FAST
def test_clip_scale_agrees_with_optax_clip_by_global_norm(seed, max_norm, scale):
    """The loop's eq. (17) factor against an independent implementation of the same rule."""
    optax = pytest.importorskip("optax")
    rng = np.random.default_rng(seed)
    g = {"a": jnp.asarray(rng.normal(size=(3, 4)) * scale, jnp.float32),
         "b": jnp.asarray(rng.normal(size=(5,)) * scale, jnp.float32)}
    want, _ = optax.clip_by_global_norm(max_norm).update(g, optax.EmptyState())
    got = clipped(g, max_norm)
    for k in g:
        np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=1e-5, atol=1e-6)


def test_clip_grad_examples():
    g = Wires(jnp.array([[3.0]]), jnp.array([[4.0]]))  # global norm 5
    c = clipped(g, 1.0)
    np.testing.assert_allclose(np.asarray(c.theta), [[0.6]], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(c.U), [[0.8]], rtol=1e-6)
    same = clipped(g, 10.0)
    np.testing.assert_array_equal(np.asarray(same.theta), [[3.0]])
    np.testing.assert_array_equal(np.asarray(same.U), [[4.0]])
    off = clipped(g, math.inf)
    np.testing.assert_array_equal(np.asarray(off.U), [[4.0]])


# scale 0 or ≥ 1e-20: smaller scales make float32 subnormals, which XLA's CPU code flushes to zero
@given(seed=st.integers(0, 2**31 - 1), max_norm=st.floats(0.01, 10.0),
       scale=st.one_of(st.just(0.0), st.floats(1e-20, 20.0)))
@FAST
def test_clip_grad_property(seed, max_norm, scale):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(3, 4)) * scale, rng.normal(size=(2,)) * scale
    g = (jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))
    norm = math.sqrt(np.sum(np.asarray(g[0], np.float64) ** 2) + np.sum(np.asarray(g[1], np.float64) ** 2))
    c = clipped(g, max_norm)
    cnorm = math.sqrt(np.sum(np.asarray(c[0], np.float64) ** 2) + np.sum(np.asarray(c[1], np.float64) ** 2))
    assert cnorm <= max_norm * (1 + 1e-5)
    if norm <= max_norm:
        np.testing.assert_allclose(np.asarray(c[0]), np.asarray(g[0]), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(c[1]), np.asarray(g[1]), rtol=1e-6)
    else:
        assert cnorm == pytest.approx(max_norm, rel=1e-5)
        f = max_norm / norm  # same direction, global scale
        np.testing.assert_allclose(np.asarray(c[0]), np.asarray(g[0]) * f, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(np.asarray(c[1]), np.asarray(g[1]) * f, rtol=1e-5, atol=1e-7)


# ----------------------------------------------------------------------------------------------
# Boltzmann, eq. (18)


@jax.jit
def _sample_many(keys, q, tau):
    return jax.vmap(lambda k: learner.boltzmann(k, q, tau))(keys)


def _softmax64(q, tau):
    z = (np.asarray(q, np.float64) - np.max(q)) / tau
    e = np.exp(z)
    return e / e.sum()


def _chi2(counts, p):
    n = counts.sum()
    mask = p * n > 0
    return float(np.sum((counts[mask] - n * p[mask]) ** 2 / (n * p[mask]))), int(mask.sum()) - 1


@pytest.mark.parametrize("tau", [0.03, 0.1, 1.0])
def test_boltzmann_frequencies(tau):
    q = jnp.array([0.1, 0.0, -0.05, 0.08, 0.02, 0.095])
    N = 40000
    idx = np.asarray(_sample_many(jax.random.split(jax.random.PRNGKey(1), N), q, jnp.float32(tau)))
    assert idx.min() >= 0 and idx.max() < q.shape[0]
    counts = np.bincount(idx, minlength=q.shape[0]).astype(np.float64)
    p = _softmax64(np.asarray(q), tau)
    stat, dof = _chi2(counts, p)
    assert stat < 30.0, (stat, dof, counts / N, p)  # chi² with 5 dof: P(>30) ≈ 1.5e-5
    # the test is sensitive: uniform or greedy frequencies would fail it
    assert _chi2(counts, np.full(6, 1 / 6))[0] > 100.0 or tau >= 1.0


def test_boltzmann_huge_values_are_stable():
    """Without max-subtraction exp(1e5) overflows; eq. (18) must still give softmax frequencies."""
    q = jnp.array([1e5, 1e5 - 1.0, 1e5 - 2.0, -1e5], jnp.float32)
    N = 20000
    idx = np.asarray(_sample_many(jax.random.split(jax.random.PRNGKey(2), N), q, jnp.float32(1.0)))
    counts = np.bincount(idx, minlength=4).astype(np.float64)
    p = _softmax64(np.array([0.0, -1.0, -2.0, -2e5]), 1.0)
    assert counts[3] == 0
    assert _chi2(counts, p)[0] < 25.0
    # tiny temperature with huge values: the best is chosen every time, never NaN / out of range
    q = jnp.array([3e30, -3e30, 2.9e30], jnp.float32)
    idx = np.asarray(_sample_many(jax.random.split(jax.random.PRNGKey(3), 2000), q, jnp.float32(1e-30)))
    assert np.all(idx == 0)
    q = jnp.array([-1e30, -1e30 + 0.0, 5.0], jnp.float32)
    idx = np.asarray(_sample_many(jax.random.split(jax.random.PRNGKey(4), 2000), q, jnp.float32(0.03)))
    assert np.all(idx == 2)


def test_boltzmann_never_picks_zero_probability(monkeypatch):
    q = jnp.array([-1e3, 0.0, -0.01], jnp.float32)  # p_0 underflows to exactly 0 at τ = 0.03
    assert float(jax.nn.softmax((q - q.max()) / 0.03)[0]) == 0.0
    # the smallest value jax.random.uniform can return is 0.0 (P ≈ 2^-23 per draw)
    monkeypatch.setattr(jax.random, "uniform", lambda key, *a, **k: jnp.float32(0.0))
    assert int(learner.boltzmann(jax.random.PRNGKey(0), q, 0.03)) != 0


def test_boltzmann_equal_values_uniform():
    q = jnp.full((4,), -3.7)
    N = 20000
    idx = np.asarray(_sample_many(jax.random.split(jax.random.PRNGKey(5), N), q, jnp.float32(0.03)))
    counts = np.bincount(idx, minlength=4).astype(np.float64)
    assert _chi2(counts, np.full(4, 0.25))[0] < 25.0


# ----------------------------------------------------------------------------------------------
# Schedules


def alpha_schedule(h):
    """α(N_eps) as the training loop computes it (``h``: a LearnerConfig or a Hyper)."""
    return lambda n: learner.decayed(h.alpha0, h.alpha_decay, h.alpha_min, n)


def tau_schedule(h):
    """τ(N_eps) as the training loop computes it (:meth:`Trainer.tau`)."""
    return lambda n: learner.decayed(h.tau0, h.tau_decay, h.tau_min, n)


@pytest.mark.parametrize("alpha0,decay,floor", [(0.7, 0.002, 0.0), (0.3, 0.002, 0.05), (0.5, 0.0, 0.1),
                                                (0.7, 0.05, 0.2)])
def test_step_size_schedule(alpha0, decay, floor):
    cfg = LearnerConfig(alpha0=alpha0, alpha_decay=decay, alpha_min=floor)
    sched = alpha_schedule(cfg)
    for N in (0, 1, 10, 100, 1000, 5000):
        want = max(alpha0 * math.exp(-decay * N), min(floor, alpha0))
        assert float(sched(N)) == pytest.approx(want, rel=1e-5), N
        assert float(sched(jnp.int32(N))) == pytest.approx(want, rel=1e-5)
    # paper §V-A: α = 0.7 exp(−0.002 N_eps)
    if (alpha0, decay, floor) == (0.7, 0.002, 0.0):
        assert float(sched(1000)) == pytest.approx(0.7 * math.exp(-2.0), rel=1e-5)


@pytest.mark.parametrize("tau0,decay,floor", [(0.03, 0.001, 1e-30), (0.1, 0.005, 1e-30), (5.0, 0.004, 0.5),
                                              (0.1, 0.0, 1e-30)])
def test_temperature_schedule(tau0, decay, floor):
    cfg = LearnerConfig(tau0=tau0, tau_decay=decay, tau_min=floor)
    sched = tau_schedule(cfg)
    for N in (0, 3, 100, 999, 10000):
        want = max(tau0 * math.exp(-decay * N), min(floor, tau0))
        assert float(sched(N)) == pytest.approx(want, rel=1e-5), N


@pytest.mark.parametrize("init,decay,floor", [(0.7, 0.002, 0.0), (0.3, 0.002, 0.05), (5.0, 0.004, 0.5)])
def test_schedules_agree_with_optax_exponential_decay(init, decay, floor):
    """α and τ = init·exp(−δ·N_eps) floored at the minimum: optax's exponential_decay with decay
    rate exp(−δ) per episode and end value the floor is the same schedule (floor ≤ init)."""
    optax = pytest.importorskip("optax")
    ref = optax.exponential_decay(init, transition_steps=1, decay_rate=math.exp(-decay), end_value=floor)
    for N in (0, 1, 10, 100, 1000, 5000):
        assert float(learner.decayed(init, decay, floor, N)) == pytest.approx(float(ref(N)), rel=1e-4), N  # optax: float32 rate**N


def test_schedule_from_hyper_matches_config():
    if not hasattr(learner, "hyper"):
        pytest.skip("no Hyper in this version")
    cfg = LearnerConfig(alpha0=0.3, alpha_decay=0.002, alpha_min=0.05, tau0=5.0, tau_decay=0.004, tau_min=0.1)
    h = learner.hyper(cfg)
    for N in (0, 50, 500, 2000):
        assert float(alpha_schedule(h)(N)) == pytest.approx(float(alpha_schedule(cfg)(N)), rel=1e-6)
        assert float(tau_schedule(h)(N)) == pytest.approx(float(tau_schedule(cfg)(N)), rel=1e-6)


def test_config_validation():
    LearnerConfig()
    for bad in (dict(gamma=1.0), dict(gamma=-0.1), dict(lam=1.5), dict(alpha0=0.0), dict(tau0=-1.0),
                dict(alpha_decay=-0.1), dict(trace_max=0.0), dict(grad_clip=0.0), dict(gamma="x")):
        with pytest.raises(ValueError):
            LearnerConfig(**bad)
