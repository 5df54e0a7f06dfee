"""Wire-fitting, paper eqs. (2)-(6) and (8).

Wires i ∈ W have values q_i(x) = θ_i·φ(x) (6a) and constant controls u_i(x) = U_i (6b):

    Q(x,u) = Σ_i w_i q_i / Σ_i w_i,   w_i = 1/(d_i + ε)                                      (2)
    d_i    = ||u − U_i||² + C [max_i' q_i'(x) − q_i(x)]                                      (3)

with a small ε in place of the limit ε → 0⁺. Then max_u Q = max_i q_i (4) and the greedy action is
the control of the best wire (5).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Wires(NamedTuple):
    """Wire-fitting parameters θ (eq. 8): per wire a value weight θ_i (K,) and a control U_i."""

    theta: jax.Array  # (W, K)
    U: jax.Array  # (W, du)


def wire_values(params: Wires, phi: jax.Array) -> jax.Array:
    """q_i(x) = θ_i·φ(x) for every wire (6a)."""
    return params.theta @ phi


def _weights(q, U, u, C, eps):
    d = jnp.sum((u[None, :] - U) ** 2, axis=-1) + C * (jnp.max(q) - q)
    return 1.0 / (d + eps)


def value(params: Wires, phi, u, C: float = 1e-3, eps: float = 1e-4):
    """Q(x, u) of eqs. (2)-(3)."""
    q = wire_values(params, phi)
    w = _weights(q, params.U, u, C, eps)
    return jnp.sum(w * q) / jnp.sum(w)


def value_and_factors(q, U, u, C: float = 1e-3, eps: float = 1e-4):
    """Q(x, u) and the factors of its gradient (eq. 8) from the wire values q = q_i(x):
    (Q, ∂Q/∂q, ∂Q/∂U). With S = Σ w_i, m = argmax_i q_i:
      ∂Q/∂q_j = w_j/S + C w_j² (q_j − Q)/S − [j = m] C Σ_i w_i² (q_i − Q)/S
      ∂Q/∂U_j = 2 w_j² (q_j − Q)(u − U_j)/S
    (the max term is differentiated as the selected unit, which is what jax.grad gives).
    ∂Q/∂θ_j = (∂Q/∂q_j) φ(x) is rank one, so the training loop never has to build it.
    """
    w = _weights(q, U, u, C, eps)
    S = jnp.sum(w)
    Q = jnp.sum(w * q) / S
    b = w * w * (q - Q) / S
    m = jnp.argmax(q)
    dq = w / S + C * b - C * jnp.sum(b) * (jnp.arange(q.shape[0]) == m)
    return Q, dq, 2.0 * b[:, None] * (u[None, :] - U)


def greedy(params: Wires, phi):
    """Eqs. (4)-(5): (max_u Q(x,u), index of the best wire); its control is U[index]."""
    q = wire_values(params, phi)
    i = jnp.argmax(q)
    return q[i], i
