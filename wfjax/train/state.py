"""The records a learner carries between control steps, and the pytree select that threads an
episode's end through them.

A learner's state (:class:`LearnerState`) comes in named parts: ``agent`` (θ, trace,
hyper-parameters, key; ``method=nac``: its critic), ``choice`` (what was stored when the running action
was chosen: Q, V, ∇Q; ``method=nac``: the refinement's sample),
``action`` (the running action), ``ep`` (episode counters and return), ``x`` and ``env``. The
following phase changes ``x``, ``env``, ``action`` and ``ep`` (θ and the trace stay out of its
loop). Checkpoints store the state flat, in the layout of :data:`wfjax.io.checkpoint.STORED`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp

from ..core.action_sets import Execution
from ..core.learner import Hyper
from ..envs.base import EpisodeFlags


@chex.dataclass
class Agent:
    """What learns: θ, its eligibility trace, the hyper-parameters and the RNG key."""

    params: Any  # θ of the action set (value weights; wire controls U_i for WF-DCOB / wire-fitting)
    trace: Any  # eligibility trace e of eq. (1), shaped like θ
    hyper: Hyper  # this learner's hyper-parameters (a sweep gives learners different values)
    key: jax.Array
    critic: Any = None  # method=nac: the actor-critic's statistics and values (wfjax.core.nac.Critic); else None


@chex.dataclass
class Choice:
    """What was stored when the running action was chosen at x_n (the reference's oldQ, oldV,
    old_grad): the values eq. (1) needs at the next decision."""

    i: jax.Array  # index of the action / wire
    u: jax.Array  # its action vector
    phi: jax.Array  # φ(x_n)
    q: jax.Array  # Q(x_n, u_n)
    v: jax.Array  # V(x_n)
    g_dq: jax.Array  # ∂Q(x_n, u_n)/∂q_i (∇ of the value weights: g_dq ⊗ φ(x_n))
    g_rest: Any  # the rest of ∇_θ Q(x_n, u_n) (wire controls U_i; DCOB: None)
    sample: Any = None  # method=nac: the refinement drawn (wfjax.core.nac.Sample: z, its mean, σ); else None


@chex.dataclass
class Action:
    """The running action: its execution and what it has gathered so far."""

    exe: Execution
    R: jax.Array  # reward accumulated during the action
    waiting: jax.Array  # it has ended: a decision is due


@chex.dataclass
class Episode:
    """The running episode and the learner's totals."""

    n: jax.Array  # completed episodes N_eps (the running episode's index)
    over: jax.Array  # the running episode has ended
    ret: jax.Array  # its return so far
    steps: jax.Array  # its control steps so far
    bad: jax.Array  # episode of the first non-finite update (-1: none)
    env_steps: jax.Array  # control steps taken in all episodes


@chex.dataclass
class LearnerState:
    """Everything one learner carries between control steps. The following phase changes ``x``,
    ``env``, ``action`` and ``ep``; the decision phase everything but ``env``.

    ``params``, ``episode``, ``bad_episode`` and ``env_steps`` are the host's read-only view
    (trained θ, episodes completed, first non-finite episode, control steps)."""

    agent: Agent
    choice: Choice
    action: Action
    ep: Episode
    x: jax.Array  # current observation
    env: Any  # the env state

    @property
    def params(self):
        return self.agent.params

    @property
    def episode(self) -> jax.Array:
        return self.ep.n

    @property
    def bad_episode(self) -> jax.Array:
        return self.ep.bad

    @property
    def env_steps(self) -> jax.Array:
        return self.ep.env_steps


@chex.dataclass
class Records:
    """Fixed-size per-episode logs of one learner (written only when an episode ends)."""

    returns: jax.Array  # (E,) undiscounted return
    lengths: jax.Array  # (E,) control steps
    outcomes: jax.Array  # (E,) OUTCOME_* code
    terms: jax.Array  # (E, T) float32: each reward term's sum over the episode (T = len(env.reward_terms))


class Carry(NamedTuple):
    """The training carry of a batch of learners (what a chunk advances and a checkpoint stores)."""

    learners: LearnerState
    records: Records


class Selection(NamedTuple):
    """A choice of action at x: what is stored with it, and its execution from step 0."""

    choice: Choice
    exe: Execution


class Updated(NamedTuple):
    """The result of Peng's Q(λ) update at x' (eq. 1)."""

    params: Any  # θ after the update and the constraints
    trace: Any
    bad_episode: jax.Array  # episode of the first non-finite update (-1: none)
    phi: jax.Array  # φ(x')
    q_old: jax.Array  # q_i(x') under the θ before the update
    critic: Any = None  # method=nac: the critic with the action's LSTD step (wfjax.core.nac.Critic)


class LogEntry(NamedTuple):
    """A finished episode's row of :class:`Records` (slot = E: no episode finished)."""

    slot: jax.Array
    ret: jax.Array
    length: jax.Array
    outcome: jax.Array
    terms: Any = None  # (T,) each reward term's episode sum (:func:`episode_terms`; set by the schedules)


class Decision(NamedTuple):
    """What a decision hands to the env side and the logs."""

    learner: LearnerState  # after the update and the next choice (without its env state)
    start: jax.Array  # the episode goes on: ``start_action`` is due
    reset: jax.Array  # the episode ended: the env is reset with ``env_key`` (and started)
    env_key: jax.Array
    entry: LogEntry


def select(mask, a, b):
    """Pytree select: ``a`` where ``mask`` else ``b`` (``mask`` broadcasts against every leaf: a
    scalar per learner, or one per row of a batch). Leaves that are the same object in both are
    passed through untouched."""
    return jax.tree.map(lambda u, v: u if u is v else jnp.where(mask, u, v), a, b)


def select_rows(mask, a, b):
    """:func:`select` of batches: ``a``'s rows where ``mask`` (B,) else ``b``'s."""
    return jax.vmap(select)(mask, a, b)


def episode_flags(env_state) -> EpisodeFlags:
    """The episode flags of a (batch of) task state(s)."""
    return EpisodeFlags(terminal=env_state.terminal, outcome=env_state.outcome, invalid=env_state.invalid)


def episode_terms(env_state, names: tuple[str, ...]) -> jax.Array:
    """The episode sums of the reward terms ``names`` of a (batch of) task state(s), stacked on a
    last axis in ``names`` order: (..., T) float32; (..., 0) for a task without terms."""
    if not names:
        return jnp.zeros(jnp.shape(env_state.terminal) + (0,), jnp.float32)
    return jnp.stack([env_state.terms[n].astype(jnp.float32) for n in names], axis=-1)
