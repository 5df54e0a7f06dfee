"""DCOB reference trajectories, paper §III-B: the cubic of eqs. (9)-(10), the interval of
eqs. (11)-(12) and the abbreviation step.

The cubic (the reference's "AccMin2", docs/algorithms.md#cubic-trajectory) starts at the current
position with a *free* initial velocity and reaches the target position, velocity and acceleration
at T_f:

    q^d(t_n) = C_p(x_n),  q^d(t_n+T_f) = q_f,  q̇^d(t_n+T_f) = q̇_f,  q̈^d(t_n+T_f) = q̈_f.   (10)

Written in normalised time s = t/T_f (so that T_f → 0 is harmless):

    q^d = q_0 + Δq (3s − 3s² + s³) + q̇_f T_f (−2s + 3s² − s³) + q̈_f T_f² (s/2 − s² + s³/2).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_TINY = 1e-9


def cubic(q0, qf, dqf, ddqf, T, t):
    """q^d(t_n + t) of eqs. (9)-(10) for t in [0, T] (t is clamped to [0, T])."""
    s = jnp.clip(t / jnp.maximum(T, _TINY), 0.0, 1.0)
    return (
        q0
        + (qf - q0) * (3 * s - 3 * s**2 + s**3)
        + dqf * T * (-2 * s + 3 * s**2 - s**3)
        + ddqf * T**2 * (s / 2 - s**2 + s**3 / 2)
    )


def interval_unit(q_target, q_now):
    """δC_p of eq. (11): max_j |q_target[j] − q_now[j]| (the max-abs norm; the absolute value is
    what the reference implementation takes and what makes the interval positive)."""
    return jnp.max(jnp.abs(q_target - q_now))


def interval(g, q_target, q_now):
    """T_f = g · δC_p (eq. 12)."""
    return g * interval_unit(q_target, q_now)


def distance(a, b, norm: str):
    """||a − b|| in the L2 (paper) or max-abs (reference maze) norm."""
    d = a - b
    return jnp.max(jnp.abs(d)) if norm == "max" else jnp.sqrt(jnp.sum(d * d))


def abbreviated(T, dn_x, d):
    """Abbreviating step of §III-B: T_n = (d_n(x)/d)·T_f when d_n(x) < d, else T_f.

    ``dn_x`` = Σ_k φ_k(x) d_n(k), the feature-weighted nearest-BF distance at the current state;
    ``d`` = distance from the current position to the target.
    """
    return jnp.where(dn_x < d, dn_x / jnp.maximum(d, _TINY) * T, T)


def num_steps(T_n, dt, max_steps: int):
    """Control steps that follow t_a ∈ [0, T_n): ceil(T_n/dt), at least 1, at most ``max_steps``."""
    n = jnp.ceil(T_n / dt - 1e-4).astype(jnp.int32)
    return jnp.clip(n, 1, max_steps)


def feature_weighted_dn(phi: jax.Array, dn: jax.Array):
    """d_n(x) = Σ_k φ_k(x) d_n(k)."""
    return jnp.dot(phi, dn)
