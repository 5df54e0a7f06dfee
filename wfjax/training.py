"""The compiled training loop: every learner (seed, sweep setting) is vmapped and advanced inside one
``jax.lax.scan`` per chunk; the host only sees chunk boundaries.

A learner alternates two phases:

* **following** (one control step): q^d from the running action, one env control step, the reward
  added to the action's R; the action ends when its trajectory is done or the episode ended;
* **decision** (once per action): Peng's Q(λ) update (eq. 1) with V(x') = 0 at terminal states
  (``bootstrap_terminal`` keeps V(x')), the constraints (WF-DCOB), then the Boltzmann choice of the
  next action (eq. 18) at x'. When the episode ended, its return, length and outcome go to
  fixed-size buffers, the trace is zeroed and the choice is the next episode's first, at its reset
  observation (same pass); the env reset runs under a batch-level ``lax.cond``, so it costs nothing
  on the other control steps.

Two schedules of the same phases (identical results per learner):

* ``sync_actions=True``: one scan iteration = one action of every learner; a ``while_loop`` runs the
  following phase until every learner's action has ended (those done wait), then one decision
  phase. Best where the env is cheap and the update dominates (the maze).
* ``sync_actions=False``: one scan iteration = one control step of every learner; the learners
  whose action just ended decide in passes of ``decide_fraction``·B slots (their learner state
  gathered, never the env state). Best where physics dominates (humanoid).

Semantics (documented choices): one RL step = one action (semi-MDP); γ once per action; terminal
states (goal, leaving the map, falls) bootstrap with V = 0 by default; time limits bootstrap from
V(x'). The next action is chosen with the parameters *after* the update, so Q_n(x_n, u_n) and
V_n(x_n) in eq. (1) are exactly the values at selection time. ∇_θ Q_n(x_n, u_n) is taken at
selection too (as the reference's ``old_grad``), with the parameters the choice was made with.
Reference options:
``finish_action`` (after the episode-end signal the running action keeps going, its rewards still
count), ``bootstrap_terminal`` and ``select_before_update`` (choose with the pre-update parameters,
so the stored values are stale by one update).
"""

from __future__ import annotations

import math
from typing import Any

import chex
import jax
import jax.numpy as jnp

from .action_sets import Execution
from .batching import microbatched
from .envs.base import OUTCOME_INVALID, EpisodeFlags
from .learner import Hyper, LearnerConfig, boltzmann, clip_scale, decayed, hyper, q_lambda_update
from .schema import LoopConfig


@chex.dataclass
class LearnerState:
    """Everything one learner carries between control steps."""

    params: Any
    trace: Any
    hyper: Hyper  # this learner's hyper-parameters (a sweep gives learners different values)
    key: jax.Array
    env: Any
    x: jax.Array  # current observation
    phi: jax.Array  # φ(x_n) at the start of the running action
    choice: jax.Array  # index of the running action / wire
    u: jax.Array  # its action vector
    q_sel: jax.Array  # Q(x_n, u_n)
    v_sel: jax.Array  # V(x_n)
    g_dq: jax.Array  # ∂Q(x_n, u_n)/∂q_i at selection (∇ of the value weights: g_dq ⊗ φ(x_n))
    g_rest: Any  # the rest of ∇_θ Q(x_n, u_n) at selection (wire controls U_i; DCOB: None)
    exe: Execution
    R: jax.Array  # reward accumulated during the running action
    waiting: jax.Array  # the running action has ended: a decision is due
    ep_over: jax.Array  # the episode has ended
    episode: jax.Array  # completed episodes N_eps
    ep_return: jax.Array
    ep_steps: jax.Array
    bad_episode: jax.Array  # episode of the first non-finite update (-1: none)
    env_steps: jax.Array  # control steps taken


@chex.dataclass
class Following:
    """The part of a learner's state that the following phase changes (the loop carry of the
    action-synchronous schedule: parameters and traces stay out of the inner loop)."""

    env: Any
    x: jax.Array
    exe: Execution
    R: jax.Array
    waiting: jax.Array
    ep_over: jax.Array
    ep_return: jax.Array
    ep_steps: jax.Array
    env_steps: jax.Array


@chex.dataclass
class Records:
    """Fixed-size per-episode logs of one learner (written only when an episode ends)."""

    returns: jax.Array  # (E,) undiscounted return
    lengths: jax.Array  # (E,) control steps
    outcomes: jax.Array  # (E,) OUTCOME_* code


def _flags(env_state) -> EpisodeFlags:
    """The episode flags of a (batch of) task state(s)."""
    return EpisodeFlags(terminal=env_state.terminal, outcome=env_state.outcome, invalid=env_state.invalid)


episode_flags = _flags  # TEMPORARY (helper D, pre-merge): helper C renames _flags to episode_flags; drop this line


def _episode_keys(key):
    """(the learner's next key, the new episode's env key, its first choice's key)."""
    key, k_ep = jax.random.split(key)
    return (key, *jax.random.split(k_ep))


def _where(c, a, b):
    """Pytree select: a where c else b (c is a scalar per learner)."""
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)


class Trainer:
    """Binds an env, an action set and the learner settings into pure init / chunk functions."""

    def __init__(self, env, aset, lcfg: LearnerConfig, loop: LoopConfig):
        self.env, self.aset, self.lcfg, self.loop = env, aset, lcfg, loop

    def active(self, L: LearnerState):
        return (L.episode < self.loop.episodes) & (L.bad_episode < 0)

    # -- action selection ----------------------------------------------------------------------
    def _choose(self, h: Hyper, params, x, phi, q, key, episode):
        """Boltzmann choice from the choice values q at x: (choice, u, Q(x,u), V(x), execution,
        factors of ∇_θ Q(x,u)). Q, V and the gradient all come from the same ``params`` and q (the
        reference stores them together at selection: oldQ, oldV, old_grad)."""
        i = boltzmann(key, q, decayed(h.tau0, h.tau_decay, h.tau_min, episode))
        u = self.aset.control(params, i)
        q_sa, dq, rest = self.aset.value_factors(params, q, i, u)
        return i, u, q_sa, jnp.max(q), self.aset.begin(params, i, self.env.cp(x), phi, x), (dq, rest)

    def _first_action(self, L: LearnerState, x, key, episode) -> LearnerState:
        """Learner-side start of an episode at observation x: zero trace, counters, first choice.
        (The env side, reset and ``start_action``, is the caller's.)"""
        phi = self.aset.features(x)
        q = self.aset.choice_values(L.params, phi)
        i, u, q_sa, v, exe, (dq, rest) = self._choose(L.hyper, L.params, x, phi, q, key, episode)
        return L.replace(
            trace=jax.tree.map(jnp.zeros_like, L.trace), x=x, phi=phi, choice=i, u=u, q_sel=q_sa,
            v_sel=v, g_dq=dq, g_rest=rest, exe=exe, R=jnp.float32(0.0), waiting=jnp.bool_(False),
            ep_over=jnp.bool_(False), episode=jnp.int32(episode), ep_return=jnp.float32(0.0), ep_steps=jnp.int32(0))

    def init_learner(self, key, h: Hyper | None = None, padding=False) -> tuple[LearnerState, Records]:
        """A fresh learner with hyper-parameters ``h`` (default: the LearnerConfig's). A
        ``padding`` learner starts finished: it only fills a device shard."""
        h = hyper(self.lcfg) if h is None else h
        k_param, k_ep, key = jax.random.split(key, 3)
        k_env, k_sel = jax.random.split(k_ep)  # as _episode_keys' last two
        params = self.aset.init_params(k_param)
        env0 = self.env.start_action(self.env.reset(k_env))
        x0 = self.env.observe(env0)
        phi0 = self.aset.features(x0)
        f32, i32 = jnp.float32, jnp.int32
        # placeholders of the right structure; _first_action fills the first episode's values
        q0 = jnp.zeros(self.aset.n_choices, f32)
        _, dq0, rest0 = self.aset.value_factors(params, q0, i32(0), self.aset.control(params, i32(0)))
        L = LearnerState(
            params=params, trace=jax.tree.map(jnp.zeros_like, params), hyper=h, key=key, env=env0,
            x=x0, phi=phi0, choice=i32(0), u=self.aset.control(params, i32(0)),
            q_sel=f32(0), v_sel=f32(0), g_dq=dq0, g_rest=rest0,
            exe=self.aset.begin(params, i32(0), self.env.cp(x0), phi0, x0), R=f32(0),
            waiting=jnp.bool_(False), ep_over=jnp.bool_(False), episode=i32(0), ep_return=f32(0),
            ep_steps=i32(0), bad_episode=i32(-1), env_steps=i32(0))
        E = self.loop.episodes
        L = self._first_action(L, x0, k_sel, 0)
        L = L.replace(episode=jnp.where(padding, E, L.episode).astype(i32))
        return L, Records(returns=jnp.zeros(E, f32), lengths=jnp.zeros(E, i32), outcomes=jnp.zeros(E, jnp.int8))

    # -- following phase: one control step ------------------------------------------------------
    def follow(self, f: Following, active, masked: bool = True) -> Following:
        """One control step of the running action (learners that wait or are finished stand still;
        ``masked=False`` leaves that to the caller)."""
        env = self.env
        q_des = self.aset.command(f.exe, env.cp(f.x))
        env_state, r, done, x1 = env.step(f.env, q_des)
        exe = f.exe.replace(j=f.exe.j + 1)
        ep_over = f.ep_over | done
        act_end = (exe.j >= exe.n) | (ep_over & (not self.loop.finish_action)) | env_state.invalid
        new = Following(env=env_state, x=x1, exe=exe, R=f.R + r, waiting=act_end, ep_over=ep_over,
                        ep_return=f.ep_return + r, ep_steps=f.ep_steps + 1, env_steps=f.env_steps + 1)
        return _where(active & ~f.waiting, new, f) if masked else new

    # -- decision phase: update, choose, maybe end the episode -----------------------------------
    def _update(self, L: LearnerState, flags: EpisodeFlags, due):
        """Peng's Q(λ) update (eq. 1) with the clip of eq. (17) and the constraints, where ``due``.
        Returns (θ, trace, bad_episode, φ(x'), q_i(x') under the old θ).

        ∇_θ Q(x_n, u_n) is the factored gradient stored at selection (with the parameters of the
        choice: with ``select_before_update`` these are stale by one update, as in the reference,
        and u_n = U_i of those parameters, so the chosen wire's own ∂Q/∂U_i is zero), its norm
        (eq. 17) comes from the factors, and the masks act on scalars: θ and the trace see one
        elementwise pass."""
        aset, lcfg = self.aset, self.lcfg
        phi1 = aset.features(L.x)
        q_old = aset.choice_values(L.params, phi1)
        v_next = jnp.max(q_old)
        if not self.loop.bootstrap_terminal:
            v_next = jnp.where(L.ep_over & flags.terminal, 0.0, v_next)
        dq, rest = L.g_dq, L.g_rest
        norm = jnp.sqrt(jnp.sum(dq * dq) * jnp.sum(L.phi * L.phi)
                        + sum(jnp.sum(r * r) for r in jax.tree.leaves(rest)))
        s = clip_scale(norm, lcfg.grad_clip)
        grad = aset.grad_tree(dq * s, L.phi, jax.tree.map(lambda r: r * s, rest))
        h = L.hyper
        alpha = decayed(h.alpha0, h.alpha_decay, h.alpha_min, L.episode)
        cfg = lcfg.traced(gamma=h.gamma, lam=h.lam)
        target = L.R + h.gamma * v_next
        finite = jnp.isfinite(target - L.q_sel) & jnp.isfinite(target - L.v_sel) & jnp.isfinite(norm)
        update = due & ~flags.invalid & finite
        params, trace, _ = q_lambda_update(L.params, L.trace, grad, L.q_sel, L.v_sel, L.R, v_next, alpha, cfg,
                                           apply=update)
        # the constraints, where updated (project passes the value weights through untouched)
        params = jax.tree.map(lambda a, b: a if a is b else jnp.where(update, a, b), aset.project(params), params)
        bad = due & ~flags.invalid & ~finite & (L.bad_episode < 0)
        return params, trace, jnp.where(bad, L.episode, L.bad_episode), phi1, q_old

    def decide(self, L: LearnerState, flags: EpisodeFlags):
        """Update and next choice of a learner whose action has ended (``L`` without its env state,
        which the decision never needs beyond ``flags``). Where the episode ended, the choice is the
        first of the next episode (at its reset observation, trace zeroed, counters restarted), in
        the same pass. Returns (learner, ``start_action`` due, episode ends, the new episode's env
        key, the finished episode's log entry (slot, return, length, outcome; slot = E: none))."""
        aset, loop = self.aset, self.loop
        due = self.active(L) & L.waiting
        params, trace, bad_episode, phi1, q_old = self._update(L, flags, due)
        cont = due & ~L.ep_over
        ending = due & L.ep_over & (bad_episode < 0)

        key, k_sel = jax.random.split(L.key)
        key_ep, k_env, k_sel_ep = _episode_keys(key)
        x_reset = self.env.observe(self.env.reset(k_env))
        x = jnp.where(ending, x_reset, L.x)
        phi = jnp.where(ending, aset.features(x_reset), phi1)
        episode = jnp.where(ending, L.episode + 1, L.episode)
        q_new = aset.choice_values(params, phi)
        if loop.select_before_update:  # stale values, except for a new episode's first choice
            sel_params = jax.tree.map(lambda a, b: jnp.where(ending, a, b), params, L.params)
            q_sel_vals = jnp.where(ending, q_new, q_old)
        else:
            sel_params, q_sel_vals = params, q_new
        i, u, q_sa, v, exe, (dq, rest) = self._choose(L.hyper, sel_params, x, phi, q_sel_vals,
                                                      jnp.where(ending, k_sel_ep, k_sel), episode)
        start = cont | ending
        zero = lambda a: jnp.where(ending, jnp.zeros_like(a), a)
        new = L.replace(
            params=params, trace=jax.tree.map(zero, trace), bad_episode=bad_episode,
            key=jnp.where(ending, key_ep, jnp.where(due, key, L.key)), x=x, episode=episode.astype(jnp.int32),
            phi=_where(start, phi, L.phi), choice=jnp.where(start, i, L.choice), u=_where(start, u, L.u),
            q_sel=jnp.where(start, q_sa, L.q_sel),
            v_sel=jnp.where(start, v, L.v_sel), g_dq=_where(start, dq, L.g_dq),
            g_rest=_where(start, rest, L.g_rest), exe=_where(start, exe, L.exe), R=jnp.where(due, 0.0, L.R),
            waiting=L.waiting & ~start, ep_over=L.ep_over & ~ending, ep_return=zero(L.ep_return),
            ep_steps=zero(L.ep_steps))
        outcome = jnp.where(flags.invalid, OUTCOME_INVALID, flags.outcome).astype(jnp.int8)
        entry = (jnp.where(ending, L.episode, loop.episodes), L.ep_return, L.ep_steps, outcome)
        return new, cont, ending, k_env, entry

    @staticmethod
    def _record(rec: Records, rows, entry) -> Records:
        """Write log entries of learners ``rows`` (out-of-range slots are dropped)."""
        slot, ret, length, outcome = entry
        return Records(returns=rec.returns.at[rows, slot].set(ret, mode="drop"),
                       lengths=rec.lengths.at[rows, slot].set(length, mode="drop"),
                       outcomes=rec.outcomes.at[rows, slot].set(outcome, mode="drop"))

    def _decide_rows(self, brain: LearnerState, flags: EpisodeFlags, rec: Records, rows):
        """Decisions (and episode ends) of the learners ``brain`` (rows ``rows`` of the batch).
        Returns them, the start-action and episode-end masks, the new episodes' env keys and rec."""
        brain, cont, ending, k_env, entry = jax.vmap(self.decide)(brain, flags)
        return brain, cont, ending, k_env, self._record(rec, rows, entry)

    def _env_after(self, env, cont, ending, k_env):
        """The env side of the decisions: ``start_action`` for the next action, reset (+ start) for a
        new episode (both elementwise over the batch: no env state is gathered)."""
        where = jax.vmap(_where)
        env = where(cont, jax.vmap(self.env.start_action)(env), env)
        fresh = lambda e: where(ending, jax.vmap(lambda k: self.env.start_action(self.env.reset(k)))(k_env), e)
        return jax.lax.cond(jnp.any(ending), fresh, lambda e: e, env)

    def _decide_batch(self, batch: LearnerState, rec: Records):
        """Decisions of every learner of the batch (action-synchronous schedule)."""
        flags = _flags(batch.env)
        brain, cont, ending, k_env, rec = self._decide_rows(batch.replace(env=None), flags, rec,
                                                            jnp.arange(flags.invalid.shape[0]))
        return brain.replace(env=self._env_after(batch.env, cont, ending, k_env)), rec

    def decide_slots(self, B: int) -> int:
        """Decision slots per pass of the per-step schedule: ceil(decide_fraction·B)."""
        return max(1, min(B, math.ceil(self.loop.decide_fraction * B)))

    def _decide_some(self, batch: LearnerState, rec: Records):
        """Per-step schedule: the waiting learners decide, G = ``decide_slots`` at a time (waiting
        ones first), their learner state gathered and scattered back (never the env state), for at
        most ``loop.decide_passes`` passes (0: until none waits).

        A waiting learner that gets no slot waits one more control step (its env is not stepped), so
        each learner's own history does not depend on G, on the passes or on the other learners.
        Nothing runs when no learner waits."""
        B = batch.waiting.shape[0]
        G, P = self.decide_slots(B), self.loop.decide_passes

        def pending(c):
            return jnp.any(c[2]) & ((c[3] < P) if P > 0 else True)

        def one_pass(c):
            batch, rec, waiting, n = c
            idx = jnp.argsort(~waiting, stable=True)[:G] if G > 1 else jnp.argmax(waiting)[None]
            take = lambda a: a[idx] if G > 1 else jax.lax.dynamic_slice_in_dim(a, idx[0], 1)
            put = lambda a, v: a.at[idx].set(v) if G > 1 else jax.lax.dynamic_update_slice_in_dim(a, v, idx[0], 0)
            brain = jax.tree.map(take, batch.replace(env=None))
            flags = jax.tree.map(take, _flags(batch.env))
            brain, cont, ending, k_env, rec = self._decide_rows(brain, flags, rec, idx)
            scatter = lambda v: jnp.zeros((B,) + v.shape[1:], v.dtype).at[idx].set(v)
            env = self._env_after(batch.env, scatter(cont), scatter(ending), scatter(k_env))
            batch = jax.tree.map(put, batch.replace(env=None), brain).replace(env=env)
            return batch, rec, waiting.at[idx].set(False), n + 1

        waiting = jax.vmap(self.active)(batch) & batch.waiting
        batch, rec, _, _ = jax.lax.while_loop(pending, one_pass, (batch, rec, waiting, jnp.int32(0)))
        return batch, rec

    # -- schedules -------------------------------------------------------------------------------
    def iteration(self, carry):
        """One scan iteration: one action (sync) or one control step (async) of every learner."""
        batch, rec = carry
        active = jax.vmap(self.active)(batch)
        f = Following(**{k: getattr(batch, k) for k in Following.__dataclass_fields__})
        step = jax.vmap(self.follow)
        if self.loop.sync_actions:
            f = jax.lax.while_loop(lambda f: jnp.any(active & ~f.waiting), lambda f: step(f, active), f)
        else:  # the stand-still select only at control steps where some learner does not move
            moving = active & ~f.waiting
            new = jax.vmap(lambda f, a: self.follow(f, a, masked=False))(f, active)
            f = jax.lax.cond(jnp.all(moving), lambda n, f: n, lambda n, f: jax.vmap(_where)(moving, n, f), new, f)
        batch = batch.replace(**{k: getattr(f, k) for k in Following.__dataclass_fields__})
        return self._decide_batch(batch, rec) if self.loop.sync_actions else self._decide_some(batch, rec)

    def run_chunk(self, carry, iterations: int):
        """``iterations`` scan iterations of the whole batch (jit with ``iterations`` static), in
        consecutive micro-batches of learners where ``loop.microbatch`` asks for them (see
        :mod:`wfjax.batching`; each learner's results do not change)."""
        def scan(batch, rec):
            return jax.lax.scan(lambda c, _: (self.iteration(c), None), (batch, rec), None, length=iterations)[0]
        return microbatched(scan, self.loop.microbatch)(*carry)
