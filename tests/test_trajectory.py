"""DCOB reference trajectories: the cubic of eqs. (9)-(10), the interval of eqs. (11)-(12), the
abbreviation step and the step count, against closed forms and the reference test vectors."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wfjax.core import trajectory

FAST = settings(max_examples=60, deadline=None)


def ref_coeffs(q0, qf, dqf, ddqf, T):
    """The reference's tgtAccMin2 coefficients (docs/algorithms.md#cubic-trajectory) c0..c3 in real time t."""
    A1, A2, A3 = (qf - q0) / T, dqf, ddqf * T
    return q0, (6 * A1 - 4 * A2 + A3) / 2, (-3 * A1 + 3 * A2 - A3) / T, (2 * A1 - 2 * A2 + A3) / (2 * T**2)


# ----------------------------------------------------------------------------------------------
# The cubic


FRACS = (0.1, 0.37, 0.5, 0.81)


@jax.jit
def _boundary_values(q0, qf, dqf, ddqf, T):
    f = lambda t: trajectory.cubic(q0, qf, dqf, ddqf, T, t)  # noqa: E731
    df = jax.grad(f)
    ddf = jax.grad(df)
    tT = T * (1 - 1e-12)  # just inside [0, T]: the clamp is not differentiated
    inner = jax.vmap(f)(T * jnp.asarray(FRACS))
    return f(0.0 * T), f(T), df(tT), ddf(tT), df(T * 1e-12), inner


@given(q0=st.floats(-2, 2), qf=st.floats(-2, 2), dqf=st.floats(-3, 3), ddqf=st.floats(-5, 5),
       T=st.floats(0.02, 2.0))
@FAST
def test_cubic_boundary_conditions_float64(q0, qf, dqf, ddqf, T):
    with jax.enable_x64(True):
        f0, fT, dfT, ddfT, df0, inner = (np.asarray(v) for v in _boundary_values(
            *(jnp.float64(v) for v in (q0, qf, dqf, ddqf, T))))
    assert f0.dtype == np.float64
    assert float(f0) == pytest.approx(q0, abs=1e-12)
    assert float(fT) == pytest.approx(qf, abs=1e-9)
    assert float(dfT) == pytest.approx(dqf, abs=1e-7)
    assert float(ddfT) == pytest.approx(ddqf, abs=1e-6)
    # the initial velocity is free: it is the reference's c1 (docs/algorithms.md#cubic-trajectory), not 0
    c0, c1, c2, c3 = ref_coeffs(q0, qf, dqf, ddqf, T)
    assert float(df0) == pytest.approx(c1, rel=1e-6, abs=1e-6)
    for frac, got in zip(FRACS, inner):
        t = frac * T
        assert float(got) == pytest.approx(c0 + c1 * t + c2 * t**2 + c3 * t**3, abs=1e-9)


@given(q0=st.floats(-2, 2), qf=st.floats(-2, 2), T=st.floats(0.005, 2.0), frac=st.floats(0.0, 1.0))
@FAST
def test_cubic_closed_form_zero_final_velocity(q0, qf, T, frac):
    with jax.enable_x64(True):
        t = frac * T
        got = float(trajectory.cubic(q0, qf, 0.0, 0.0, T, t))
        assert got == pytest.approx(q0 + (qf - q0) * (1 - (1 - t / T) ** 3), abs=1e-12)


def test_cubic_clamped_outside_interval():
    with jax.enable_x64(True):
        assert float(trajectory.cubic(0.2, 1.0, 0.0, 0.0, 0.5, 0.8)) == pytest.approx(1.0)
        assert float(trajectory.cubic(0.2, 1.0, 0.0, 0.0, 0.5, -0.1)) == pytest.approx(0.2)
        # degenerate interval: T = 0 jumps to the target, no division by zero
        assert float(trajectory.cubic(0.2, 1.0, 0.0, 0.0, 0.0, 0.01)) == pytest.approx(1.0)


def test_cubic_vectorised_per_dimension():
    q0 = jnp.array([0.0, 1.0, -0.5])
    qf = jnp.array([0.3, 0.0, -0.5])
    got = np.asarray(trajectory.cubic(q0, qf, jnp.zeros(3), jnp.zeros(3), 0.09, 0.06))
    want = np.asarray(q0) + (np.asarray(qf) - np.asarray(q0)) * (1 - (1 - 0.06 / 0.09) ** 3)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(
    "d,T,t,expected",
    [
        # the reference's test vectors (docs/algorithms.md#test-vectors)
        (0.3, 0.09, 0.06, 0.28889),  # (d=0.3, g=0.3) -> T=0.09, last command q(0.06)
        (0.1, 0.03, 0.01, 0.0704),  # (d=0.1, g=0.3) -> T=0.03, last command q(0.01)
        (0.2, 0.10, 0.09, 0.1998),  # (d=0.2, g=0.5) -> T=0.10, last command q(0.09)
    ],
)
def test_cubic_reference_vectors(d, T, t, expected):
    got = float(trajectory.cubic(jnp.float32(0.0), jnp.float32(d), 0.0, 0.0, jnp.float32(T), jnp.float32(t)))
    assert got == pytest.approx(expected, abs=6e-5)
    # and the interval of those vectors: T = g·|d|
    g = {0.09: 0.3, 0.03: 0.3, 0.10: 0.5}[T]
    assert float(trajectory.interval(g, jnp.array([d]), jnp.array([0.0]))) == pytest.approx(T, rel=1e-6)


# ----------------------------------------------------------------------------------------------
# Interval, eqs. (11)-(12)


@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=6), st.floats(0.01, 2.0))
@FAST
def test_interval_is_g_times_max_abs_difference(pairs, g):
    tgt = np.array([p[0] for p in pairs])
    now = np.array([p[1] for p in pairs])
    with jax.enable_x64(True):
        unit = float(trajectory.interval_unit(jnp.asarray(tgt), jnp.asarray(now)))
        T = float(trajectory.interval(g, jnp.asarray(tgt), jnp.asarray(now)))
    assert unit == pytest.approx(np.max(np.abs(tgt - now)), abs=1e-12)
    assert T == pytest.approx(g * np.max(np.abs(tgt - now)), abs=1e-12)
    assert T >= 0.0


def test_interval_uses_absolute_value():
    # every component of target - now is negative: a signed max would give a negative interval
    assert float(trajectory.interval(0.3, jnp.array([-0.5, -0.2]), jnp.array([0.0, 0.0]))) == pytest.approx(0.15)


def test_distance_norms():
    a, b = jnp.array([0.3, -0.4]), jnp.array([0.0, 0.0])
    assert float(trajectory.distance(a, b, "l2")) == pytest.approx(0.5)
    assert float(trajectory.distance(a, b, "max")) == pytest.approx(0.4)


# ----------------------------------------------------------------------------------------------
# Abbreviation and step count


@given(T=st.floats(0.0, 2.0), dn=st.floats(0.0, 1.0), d=st.floats(1e-3, 2.0))
@FAST
def test_abbreviation_formula(T, dn, d):
    with jax.enable_x64(True):
        got = float(trajectory.abbreviated(jnp.float64(T), jnp.float64(dn), jnp.float64(d)))
    want = dn / d * T if dn < d else T
    assert got == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert got <= T + 1e-15


def test_abbreviation_examples():
    # docs/algorithms.md#abbreviation (max-norm, scale 1): d=0.3, g=0.3, d_n=0.25 -> I = g·d_n = 0.075
    assert float(trajectory.abbreviated(0.09, 0.25, 0.3)) == pytest.approx(0.075, rel=1e-6)
    # d_n >= d: not abbreviated
    assert float(trajectory.abbreviated(0.03, 0.25, 0.1)) == pytest.approx(0.03, rel=1e-6)
    assert float(trajectory.abbreviated(0.03, 0.1, 0.1)) == pytest.approx(0.03, rel=1e-6)


def test_feature_weighted_dn():
    phi = jnp.array([0.2, 0.5, 0.3])
    dn = jnp.array([0.1, 0.4, 1.0])
    assert float(trajectory.feature_weighted_dn(phi, dn)) == pytest.approx(0.02 + 0.2 + 0.3, rel=1e-6)


@pytest.mark.parametrize(
    "T_n,expected",
    [(0.075, 8), (0.03, 3), (0.1, 10), (0.0999, 10), (0.1001, 11), (0.001, 1), (0.0, 1), (0.01, 1),
     (0.0149, 2)],
)
def test_num_steps_examples(T_n, expected):
    assert int(trajectory.num_steps(jnp.float32(T_n), 0.01, 1000)) == expected


def test_num_steps_clipped():
    assert int(trajectory.num_steps(jnp.float32(50.0), 0.01, 300)) == 300
    assert int(trajectory.num_steps(jnp.float32(-1.0), 0.01, 300)) == 1


@given(T_n=st.floats(0.0, 3.0), dt=st.sampled_from([0.01, 0.005, 0.02]), max_steps=st.integers(1, 400))
@FAST
def test_num_steps_ceil_semantics(T_n, dt, max_steps):
    n = int(trajectory.num_steps(jnp.float32(T_n), dt, max_steps))
    assert 1 <= n <= max_steps
    exact = math.ceil(T_n / dt)
    if abs(T_n / dt - round(T_n / dt)) > 1e-3:  # away from integer ratios (float32 rounding)
        assert n == min(max(exact, 1), max_steps)
    # the steps cover the abbreviated interval unless clipped, and no step is superfluous
    if n < max_steps:
        assert n * dt >= T_n - 1e-3 * dt
    if n > 1:
        assert (n - 1) * dt < T_n + 1e-3 * dt
