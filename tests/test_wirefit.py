"""Wire-fitting, eqs. (2)-(5) and the analytic gradient of eq. (8), against an independent numpy
implementation, jax.grad and central finite differences (float64)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from wfjax.core import wirefit
from wfjax.core.wirefit import Wires

FAST = settings(max_examples=50, deadline=None)


def np_value(theta, U, phi, u, C, eps):
    """Eqs. (2)-(3) in float64 numpy."""
    q = theta @ phi
    d = np.sum((u[None, :] - U) ** 2, axis=1) + C * (q.max() - q)
    w = 1.0 / (d + eps)
    return float(np.sum(w * q) / np.sum(w))


def random_wires(rng, W, K, du, q_gap=1e-2):
    """Random wires whose best and second-best values are at least ``q_gap`` apart (no ties)."""
    while True:
        theta = rng.normal(size=(W, K))
        phi = rng.dirichlet(np.ones(K))
        q = np.sort(theta @ phi)
        if W == 1 or q[-1] - q[-2] > q_gap:
            return theta, rng.uniform(-1, 1, size=(W, du)), phi


def value_and_grad(params: Wires, phi, u, C: float = 1e-3, eps: float = 1e-4):
    """Q(x, u) and the full gradient of eq. (8) with respect to (θ_i, U_i), built from the factors
    that the training loop uses (∂Q/∂θ_j = (∂Q/∂q_j) φ(x))."""
    Q, dq, g_U = wirefit.value_and_factors(wirefit.wire_values(params, phi), params.U, u, C, eps)
    return Q, Wires(dq[:, None] * phi[None, :], g_U)


@pytest.mark.parametrize("C", [1e-3, 0.7])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_value_and_grad_against_autodiff_and_finite_differences(C, seed):
    rng = np.random.default_rng(seed)
    W, K, du, eps = 6, 4, 3, 1e-4
    theta, U, phi = random_wires(rng, W, K, du)
    with jax.enable_x64(True):
        params = Wires(jnp.asarray(theta), jnp.asarray(U))
        for _ in range(3):
            # u near one wire (large weights) or anywhere
            u = U[rng.integers(W)] + rng.normal(scale=0.05, size=du) if rng.random() < 0.5 else rng.uniform(-1, 1, du)
            Q, g = value_and_grad(params, jnp.asarray(phi), jnp.asarray(u), C, eps)
            assert float(Q) == pytest.approx(np_value(theta, U, phi, u, C, eps), rel=1e-12, abs=1e-12)
            assert float(wirefit.value(params, jnp.asarray(phi), jnp.asarray(u), C, eps)) == pytest.approx(float(Q),
                                                                                                           rel=1e-12)
            auto = jax.grad(wirefit.value)(params, jnp.asarray(phi), jnp.asarray(u), C, eps)
            np.testing.assert_allclose(np.asarray(g.theta), np.asarray(auto.theta), rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(np.asarray(g.U), np.asarray(auto.U), rtol=1e-9, atol=1e-12)
            # central finite differences of the independent numpy value
            h = 1e-6
            fd_theta = np.zeros_like(theta)
            for idx in np.ndindex(theta.shape):
                tp, tm = theta.copy(), theta.copy()
                tp[idx] += h
                tm[idx] -= h
                fd_theta[idx] = (np_value(tp, U, phi, u, C, eps) - np_value(tm, U, phi, u, C, eps)) / (2 * h)
            fd_U = np.zeros_like(U)
            for idx in np.ndindex(U.shape):
                up, um = U.copy(), U.copy()
                up[idx] += h
                um[idx] -= h
                fd_U[idx] = (np_value(theta, up, phi, u, C, eps) - np_value(theta, um, phi, u, C, eps)) / (2 * h)
            scale_t = max(1.0, np.abs(fd_theta).max())
            scale_u = max(1.0, np.abs(fd_U).max())
            np.testing.assert_allclose(np.asarray(g.theta), fd_theta, rtol=1e-5, atol=1e-6 * scale_t)
            np.testing.assert_allclose(np.asarray(g.U), fd_U, rtol=1e-5, atol=1e-6 * scale_u)


def test_max_term_gradient_is_exercised():
    """With a large C the max_i q_i term of eq. (3) contributes to ∂Q/∂θ_m of the best wire: dropping
    it gives a different gradient, so the checks above would catch a missing term."""
    rng = np.random.default_rng(3)
    theta, U, phi = random_wires(rng, 5, 3, 2)
    u = rng.uniform(-1, 1, 2)
    C, eps = 0.7, 1e-4
    with jax.enable_x64(True):
        _, g = value_and_grad(Wires(jnp.asarray(theta), jnp.asarray(U)), jnp.asarray(phi), jnp.asarray(u),
                                      C, eps)
    q = theta @ phi
    m = int(np.argmax(q))
    d = np.sum((u - U) ** 2, 1) + C * (q.max() - q)
    w = 1 / (d + eps)
    S, Q = w.sum(), (w * q).sum() / w.sum()
    without_max = (w / S + C * w * w * (q - Q) / S)[m] * phi
    assert np.abs(np.asarray(g.theta[m]) - without_max).max() > 1e-3


def test_float32_grad_matches_autodiff():
    rng = np.random.default_rng(8)
    theta, U, phi = random_wires(rng, 8, 5, 2)
    params = Wires(jnp.asarray(theta, jnp.float32), jnp.asarray(U, jnp.float32))
    u = jnp.asarray(U[2] + 0.01, jnp.float32)
    Q, g = jax.jit(value_and_grad)(params, jnp.asarray(phi, jnp.float32), u)
    auto = jax.grad(wirefit.value)(params, jnp.asarray(phi, jnp.float32), u)
    np.testing.assert_allclose(np.asarray(g.theta), np.asarray(auto.theta), rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(np.asarray(g.U), np.asarray(auto.U), rtol=1e-3, atol=1e-4)
    assert g.theta.shape == params.theta.shape and g.U.shape == params.U.shape


# ----------------------------------------------------------------------------------------------
# Eqs. (4)-(5) as properties


@st.composite
def wire_sets(draw):
    W = draw(st.sampled_from([2, 7]))  # few distinct shapes: few compilations
    K = draw(st.sampled_from([1, 3]))
    du = draw(st.sampled_from([1, 3]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    scale = draw(st.sampled_from([0.1, 1.0, 10.0]))
    theta = scale * rng.normal(size=(W, K))
    phi = rng.dirichlet(np.ones(K))
    U = rng.uniform(-1, 1, size=(W, du))
    return theta, U, phi, rng


@jax.jit
def _values_at(theta, U, phi, us):
    return jax.vmap(lambda u: wirefit.value(Wires(theta, U), phi, u))(us)


@jax.jit
def _at_best(theta, U, phi, u):
    v, i = wirefit.greedy(Wires(theta, U), phi)
    return wirefit.value(Wires(theta, U), phi, u, 1e-3, 1e-7), v, i


@given(wire_sets())
@FAST
def test_eq4_value_never_exceeds_best_wire(ws):
    theta, U, phi, rng = ws
    q = theta @ phi
    us = np.concatenate([rng.uniform(-1.5, 1.5, size=(2000, U.shape[1])), U,
                         U + rng.normal(scale=1e-3, size=U.shape)])
    with jax.enable_x64(True):
        vals = np.asarray(_values_at(jnp.asarray(theta), jnp.asarray(U), jnp.asarray(phi), jnp.asarray(us)))
    tol = 1e-9 * max(1.0, np.abs(q).max())
    assert vals.max() <= q.max() + tol
    assert vals.min() >= q.min() - tol  # a weighted mean of the wire values


@given(wire_sets())
@FAST
def test_eq4_eq5_best_wire_attains_max_with_small_eps(ws):
    theta, U, phi, _ = ws
    q = theta @ phi
    m = int(np.argmax(q))
    sep = np.sqrt(np.sum((U - U[m]) ** 2, axis=1))
    sep[m] = np.inf
    assume(sep.min() > 0.05)
    with jax.enable_x64(True):
        Q_m, v, i = _at_best(jnp.asarray(theta), jnp.asarray(U), jnp.asarray(phi), jnp.asarray(U[m]))
        Q_m = float(Q_m)
    spread = q.max() - q.min()
    assert Q_m == pytest.approx(q[m], abs=1e-2 * spread + 1e-12)
    assert int(i) == m  # eq. (5): the greedy control is the best wire's U
    assert float(v) == pytest.approx(q.max(), rel=1e-12, abs=1e-12)


def test_greedy_and_wire_values():
    theta = jnp.array([[1.0, 0.0], [0.0, 2.0], [0.5, 0.5]])
    phi = jnp.array([0.3, 0.7])
    np.testing.assert_allclose(np.asarray(wirefit.wire_values(Wires(theta, jnp.zeros((3, 1))), phi)), [0.3, 1.4, 0.5],
                               rtol=1e-6)
    v, i = wirefit.greedy(Wires(theta, jnp.zeros((3, 1))), phi)
    assert int(i) == 1 and float(v) == pytest.approx(1.4)
