"""The two batch schedules of the semi-MDP step (:mod:`.semimdp`): how a batch of vmapped learners
interleaves its following and decision phases. Both give every learner the same results (its own
history never depends on the other learners).

* **action-synchronous** (``loop.sync_actions=true``): one iteration = one action of every learner:
  :func:`follow_actions` runs control steps until every active learner's action has ended (those
  done wait), then :func:`decide_all` decides for all. Best where the env is cheap and the update
  dominates (the maze).
* **per-step** (``loop.sync_actions=false``): one iteration = one control step of every learner
  (:func:`follow_step`); :func:`decide_some` lets the learners whose action just ended decide in
  passes of ``decide_fraction``·B slots, their learner state gathered (never the env state). Best
  where physics dominates (humanoid).

``method=nac`` adds the actor steps that are due after each batch of decisions (:func:`improve_some`).
In both, the env side of the decisions (``start_action``, the reset of a new episode) runs
elementwise over the batch (:func:`env_after`), the reset under a batch-level ``lax.cond`` so that
it costs nothing on the other iterations. The functions take the :class:`~.trainer.Trainer` that
binds env, action set and settings.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp

from . import semimdp
from .state import Carry, Decision, LearnerState, LogEntry, Records, episode_flags, episode_terms, select_rows

if TYPE_CHECKING:
    from .trainer import Trainer

# rows of at least this many bytes (θ and the trace of the humanoid learners) move by unrolled row
# copies when there are at most UNROLLED_SLOTS slots; other rows by one gather / scatter (one slot:
# always a row copy)
UNROLLED_SLOTS = 16
UNROLLED_ROW_BYTES = 1 << 16


class Passes(NamedTuple):
    """The loop carry of the per-step schedule's decision passes."""

    batch: LearnerState
    records: Records
    waiting: jax.Array  # learners still waiting for a slot
    n: jax.Array  # passes done


def slot_moves(idx, G: int):
    """``take(a)`` = rows ``idx`` (G distinct indices) of ``a`` and ``put(a, v)`` = ``a`` with those
    rows replaced by ``v``. For large rows and up to :data:`UNROLLED_SLOTS` slots these are G
    ``dynamic_slice`` / ``dynamic_update_slice`` row copies, which XLA's CPU backend runs faster than
    one gather / scatter of the same rows (``benchmarks/slot_moves.py``); small rows keep the gather
    (fewer ops to compile), except for one slot. The values moved are the same either way."""
    def unrolled(a):
        big = a.dtype.itemsize * math.prod(a.shape[1:]) >= UNROLLED_ROW_BYTES
        return G == 1 or (G <= UNROLLED_SLOTS and big)

    def take(a):
        if not unrolled(a):
            return a[idx]
        return jnp.concatenate([jax.lax.dynamic_slice_in_dim(a, idx[k], 1) for k in range(G)])

    def put(a, v):
        if not unrolled(a):
            return a.at[idx].set(v)
        for k in range(G):
            a = jax.lax.dynamic_update_slice_in_dim(a, v[k:k + 1], idx[k], 0)
        return a

    return take, put


def decide_slots(loop, B: int) -> int:
    """Decision slots per pass of the per-step schedule: ceil(decide_fraction·B), 1 to B."""
    return max(1, min(B, math.ceil(loop.decide_fraction * B)))


# -- the following phase ----------------------------------------------------------------------------
def _moving(batch: LearnerState) -> LearnerState:
    """The part of the batch the following phase changes (θ, trace and the stored choice stay out of
    its loop)."""
    return batch.replace(agent=None, choice=None)


def follow_actions(tr: Trainer, batch: LearnerState) -> LearnerState:
    """Action-synchronous following: control steps of every active learner until each one's action
    has ended (a learner whose action ended waits)."""
    active = jax.vmap(tr.active)(batch)
    step = jax.vmap(tr.follow)
    moving = jax.lax.while_loop(lambda m: jnp.any(active & ~m.action.waiting), lambda m: step(m, active),
                                _moving(batch))
    return moving.replace(agent=batch.agent, choice=batch.choice)


def follow_step(tr: Trainer, batch: LearnerState) -> LearnerState:
    """Per-step following: one control step of every active learner whose action runs; the
    stand-still select only at control steps where some learner does not move."""
    active, moving = jax.vmap(tr.active)(batch), _moving(batch)
    go = active & ~moving.action.waiting
    new = jax.vmap(lambda m, a: tr.follow(m, a, masked=False))(moving, active)
    moving = jax.lax.cond(jnp.all(go), lambda n, m: n, lambda n, m: select_rows(go, n, m), new, moving)
    return moving.replace(agent=batch.agent, choice=batch.choice)


# -- the decision phase -----------------------------------------------------------------------------
def record(rec: Records, rows, entry: LogEntry) -> Records:
    """Write log entries of learners ``rows`` (out-of-range slots are dropped)."""
    return Records(returns=rec.returns.at[rows, entry.slot].set(entry.ret, mode="drop"),
                   lengths=rec.lengths.at[rows, entry.slot].set(entry.length, mode="drop"),
                   outcomes=rec.outcomes.at[rows, entry.slot].set(entry.outcome, mode="drop"),
                   terms=rec.terms.at[rows, entry.slot].set(entry.terms, mode="drop"))


def decide_rows(tr: Trainer, brain: LearnerState, flags, terms, rec: Records, rows) -> tuple[Decision, Records]:
    """Decisions (and episode ends) of the learners ``brain`` (rows ``rows`` of the batch), and
    the records with their finished episodes written; ``terms`` (rows, T): the reward terms'
    episode sums of their env states (:func:`~.state.episode_terms`), an ended episode's row of
    ``Records.terms``."""
    d = jax.vmap(tr.decide)(brain, flags)
    if tr.aset.refines:  # method=nac: the actor steps that are due, after the decisions
        d = d._replace(learner=improve_some(tr, d.learner))
    return d, record(rec, rows, d.entry._replace(terms=terms))


def improve_some(tr: Trainer, brain: LearnerState) -> LearnerState:
    """``method=nac``: the actor step (:func:`.semimdp.improve`: an LSTD solve, or W ← W + step·w of the
    incremental critic, then vmapped) of the learners of
    ``brain`` whose ``update_every``-th action has just been accumulated, under a batch-level
    ``lax.cond``, so that the solve costs nothing at the decisions where no learner is due (under
    ``vmap`` a per-learner ``cond`` would run it at every decision). The LSTD critic solves one
    learner at a time (``lax.map``): jaxlib's batched LU on the CPU spreads its batch over the
    intra-op thread pool and waits for it, which deadlocks when every pool thread runs a device of a
    multi-device CPU run (``cpu_devices`` > 1); the incremental critic has no solve and is vmapped.
    The next choice of those learners
    was made before the step; its sample stores the mean it was drawn around, so its ψ stays exact."""
    due = jax.vmap(lambda L: semimdp.improve_due(tr.aset, L))(brain)
    one = lambda L: semimdp.improve(tr.aset, L)
    every = jax.vmap(one) if tr.aset.critic == "td" else lambda b: jax.lax.map(one, b)
    return jax.lax.cond(jnp.any(due), every, lambda b: b, brain)


def env_after(env_model, env, start, reset, env_key):
    """The env side of the decisions: ``start_action`` for the next action, reset (+ start) for a
    new episode (both elementwise over the batch: no env state is gathered)."""
    env = select_rows(start, jax.vmap(env_model.start_action)(env), env)
    fresh = lambda e: select_rows(reset, jax.vmap(lambda k: env_model.start_action(env_model.reset(k)))(env_key), e)
    return jax.lax.cond(jnp.any(reset), fresh, lambda e: e, env)


def decide_all(tr: Trainer, batch: LearnerState, rec: Records) -> Carry:
    """Action-synchronous decisions: every learner of the batch at once."""
    flags = episode_flags(batch.env)
    d, rec = tr._decide_rows(batch.replace(env=None), flags, episode_terms(batch.env, tr.env.reward_terms), rec,
                             jnp.arange(flags.invalid.shape[0]))
    return Carry(d.learner.replace(env=tr._env_after(batch.env, d.start, d.reset, d.env_key)), rec)


def decide_some(tr: Trainer, batch: LearnerState, rec: Records) -> Carry:
    """Per-step decisions: the waiting learners decide, G = :func:`decide_slots` at a time (waiting
    ones first), their learner state gathered and scattered back (never the env state), for at
    most ``loop.decide_passes`` passes (0: until none waits).

    A waiting learner that gets no slot waits one more control step (its env is not stepped), so
    each learner's own history does not depend on G, on the passes or on the other learners.
    Nothing runs when no learner waits."""
    B = batch.action.waiting.shape[0]
    G, P = tr.decide_slots(B), tr.loop.decide_passes

    def pending(c: Passes):
        return jnp.any(c.waiting) & ((c.n < P) if P > 0 else True)

    def one_pass(c: Passes) -> Passes:
        batch, waiting = c.batch, c.waiting
        idx = jnp.argsort(~waiting, stable=True)[:G] if G > 1 else jnp.argmax(waiting)[None]
        take, put = slot_moves(idx, G)
        brain = jax.tree.map(take, batch.replace(env=None))
        flags = jax.tree.map(take, episode_flags(batch.env))
        terms = take(episode_terms(batch.env, tr.env.reward_terms))
        d, rec = tr._decide_rows(brain, flags, terms, c.records, idx)
        scatter = lambda v: jnp.zeros((B,) + v.shape[1:], v.dtype).at[idx].set(v)
        env = tr._env_after(batch.env, scatter(d.start), scatter(d.reset), scatter(d.env_key))
        batch = jax.tree.map(put, batch.replace(env=None), d.learner).replace(env=env)
        return Passes(batch=batch, records=rec, waiting=waiting.at[idx].set(False), n=c.n + 1)

    waiting = jax.vmap(tr.active)(batch) & batch.action.waiting
    out = jax.lax.while_loop(pending, one_pass, Passes(batch=batch, records=rec, waiting=waiting, n=jnp.int32(0)))
    return Carry(out.batch, out.records)
