"""Peng's Q(λ) for a generic function approximator (paper eq. 1) with the gradient-norm clip of
eq. (17), Boltzmann selection (eq. 18) and the decaying step size / temperature of §V-VI.

One update is made per *action* (the semi-MDP view): R is the undiscounted sum of the rewards
received while the action ran and γ is applied once per action.

    e_n  = R_n + γ V(x_{n+1}) − V(x_n)                                                     (1b)
    e'_n = R_n + γ V(x_{n+1}) − Q(x_n, u_n)                                                (1c)
    θ   ← θ + α e_n Tr + α e'_n ∇_θ Q(x_n, u_n)                                            (1d)
    Tr  ← γλ (Tr + ∇_θ Q(x_n, u_n))                                                        (1e)
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp

from .schema import LearnerConfig


@chex.dataclass
class Hyper:
    """The sweepable hyper-parameters of one learner (``LearnerConfig.SWEEPABLE``), as (traced)
    scalars: a batch of learners can carry a grid of settings and train in one compiled loop."""

    gamma: jax.Array
    lam: jax.Array
    alpha0: jax.Array
    alpha_decay: jax.Array
    alpha_min: jax.Array
    tau0: jax.Array
    tau_decay: jax.Array
    tau_min: jax.Array


SWEEPABLE = LearnerConfig.SWEEPABLE  # Hyper's fields (tests/test_options.py keeps them equal)


class Discount(NamedTuple):
    """What eq. 1 needs of a learner besides its step size: γ and λ (scalars, possibly traced per
    learner) and the static replacing-trace clip (inf: accumulating traces). A
    :class:`~wfjax.core.schema.LearnerConfig` has the same three attributes."""

    gamma: Any
    lam: Any
    trace_max: float = math.inf


def hyper(cfg: LearnerConfig, **overrides) -> Hyper:
    """The Hyper of ``cfg`` (float32 scalars), with ``overrides`` replacing fields."""
    vals = {k: overrides.get(k, getattr(cfg, k)) for k in SWEEPABLE}
    return Hyper(**{k: jnp.float32(v) for k, v in vals.items()})


def decayed(init, rate, floor, n):
    """init·exp(−rate·N_eps), never below min(floor, init) (works on traced values)."""
    return jnp.maximum(init * jnp.exp(-rate * n), jnp.minimum(floor, init))


def boltzmann(key: jax.Array, q: jax.Array, tau) -> jax.Array:
    """Sample i with probability exp(q_i/τ)/Σ exp(q_i'/τ) (eq. 18; the max is subtracted), by
    inverting the cumulative distribution with one uniform number."""
    p = jax.nn.softmax((q - jnp.max(q)) / tau)
    c = jnp.cumsum(p)
    u = (1.0 - jax.random.uniform(key)) * c[-1]  # in (0, total]: a zero-probability first entry is never drawn
    return jnp.minimum(jnp.sum(c < u), q.shape[0] - 1).astype(jnp.int32)


def clip_scale(norm, max_norm: float):
    """Eq. (17) as a factor: 1 when ||∇_θ Q|| < C_maxgrad, else C_maxgrad/||∇_θ Q|| (the rule of
    ``optax.clip_by_global_norm``, for a gradient whose norm is known without building it)."""
    if math.isinf(max_norm):
        return jnp.float32(1.0)
    return jnp.where(norm < max_norm, 1.0, max_norm / norm)


def q_lambda_update(params, trace, grad, q_sa, v_s, reward, v_next, alpha, cfg: Discount | LearnerConfig,
                    apply=True):
    """One Peng's Q(λ) step (eq. 1b-1e). Returns (params, trace, e'_n).

    ``cfg`` (a :class:`Discount`, or a LearnerConfig) supplies gamma, lam (scalars, possibly traced)
    and the static trace_max.
    ``grad`` = ∇_θ Q(x_n, u_n) (already clipped), ``q_sa`` = Q(x_n, u_n), ``v_s`` = V(x_n),
    ``v_next`` = V(x_{n+1}) (0 at a terminal state). With ``trace_max`` finite the trace is a
    replacing trace (elementwise upper clip). Where ``apply`` is false, params and trace come back
    unchanged (the mask acts on the scalars and on ``grad``, which may then be non-finite, so the
    update stays one elementwise pass over θ and the trace).
    """
    target = reward + cfg.gamma * v_next
    e = target - v_s
    e_prime = target - q_sa
    a = jnp.where(apply, alpha, 0.0)
    e_a, ep_a = jnp.where(apply, e, 0.0), jnp.where(apply, e_prime, 0.0)
    decay = jnp.where(apply, cfg.gamma * cfg.lam, 1.0)
    grad = jax.tree.map(lambda g: jnp.where(apply, g, 0.0), grad)
    params = jax.tree.map(lambda p, t, g: p + a * (e_a * t + ep_a * g), params, trace, grad)
    trace = jax.tree.map(lambda t, g: decay * (t + g), trace, grad)
    if not math.isinf(cfg.trace_max):  # a no-op where not applied: the trace never exceeds trace_max
        trace = jax.tree.map(lambda t: jnp.minimum(t, cfg.trace_max), trace)
    return params, trace, e_prime
