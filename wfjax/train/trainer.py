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

A learner's state (:class:`LearnerState`) comes in named parts: ``agent`` (θ, trace,
hyper-parameters, key), ``choice`` (what was stored when the running action was chosen: Q, V, ∇Q),
``action`` (the running action), ``ep`` (episode counters and return), ``x`` and ``env``. The
following phase changes ``x``, ``env``, ``action`` and ``ep`` (θ and the trace stay out of its
loop); checkpoints store the state flat, by the names of :data:`STORED`.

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
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp

from ..core.action_sets import Execution
from ..core.batching import microbatched
from ..core.learner import Discount, Hyper, LearnerConfig, boltzmann, clip_scale, decayed, hyper, q_lambda_update
from ..core.schema import LoopConfig
from ..envs.base import OUTCOME_INVALID, EpisodeFlags


@chex.dataclass
class Agent:
    """What learns: θ, its eligibility trace, the hyper-parameters and the RNG key."""

    params: Any  # θ of the action set (value weights; wire controls U_i for WF-DCOB / wire-fitting)
    trace: Any  # eligibility trace e of eq. (1), shaped like θ
    hyper: Hyper  # this learner's hyper-parameters (a sweep gives learners different values)
    key: jax.Array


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


class LogEntry(NamedTuple):
    """A finished episode's row of :class:`Records` (slot = E: no episode finished)."""

    slot: jax.Array
    ret: jax.Array
    length: jax.Array
    outcome: jax.Array


class Decision(NamedTuple):
    """What a decision hands to the env side and the logs."""

    learner: LearnerState  # after the update and the next choice (without its env state)
    start: jax.Array  # the episode goes on: ``start_action`` is due
    reset: jax.Array  # the episode ended: the env is reset with ``env_key`` (and started)
    env_key: jax.Array
    entry: LogEntry


class Passes(NamedTuple):
    """The loop carry of the per-step schedule's decision passes."""

    batch: LearnerState
    records: Records
    waiting: jax.Array  # learners still waiting for a slot
    n: jax.Array  # passes done


# The on-disk checkpoint layout (format 1): a learner's state flat by these field names, the carry
# as the pair (learners, records) (``0/params/theta``, ``1/returns``). Stored name -> (part, field).
STORED: dict[str, tuple[str, str | None]] = {
    "params": ("agent", "params"), "trace": ("agent", "trace"), "hyper": ("agent", "hyper"),
    "key": ("agent", "key"), "env": ("env", None), "x": ("x", None), "phi": ("choice", "phi"),
    "choice": ("choice", "i"), "u": ("choice", "u"), "q_sel": ("choice", "q"), "v_sel": ("choice", "v"),
    "g_dq": ("choice", "g_dq"), "g_rest": ("choice", "g_rest"), "exe": ("action", "exe"), "R": ("action", "R"),
    "waiting": ("action", "waiting"), "ep_over": ("ep", "over"), "episode": ("ep", "n"),
    "ep_return": ("ep", "ret"), "ep_steps": ("ep", "steps"), "bad_episode": ("ep", "bad"),
    "env_steps": ("ep", "env_steps")}
PARTS = {"agent": Agent, "choice": Choice, "action": Action, "ep": Episode}


def stored(L: LearnerState) -> dict:
    """``L`` in the stored layout (:data:`STORED`)."""
    return {name: getattr(L, part) if field is None else getattr(getattr(L, part), field)
            for name, (part, field) in STORED.items()}


def from_stored(flat: dict) -> LearnerState:
    """Inverse of :func:`stored`."""
    parts: dict = {part: {} for part in PARTS}
    top = {}
    for name, (part, field) in STORED.items():
        if field is None:
            top[part] = flat[name]
        else:
            parts[part][field] = flat[name]
    return LearnerState(**{p: PARTS[p](**v) for p, v in parts.items()}, **top)


# rows of at least this many bytes (θ and the trace of the humanoid learners) move by unrolled row
# copies when there are at most UNROLLED_SLOTS slots; other rows by one gather / scatter (one slot:
# always a row copy)
UNROLLED_SLOTS = 16
UNROLLED_ROW_BYTES = 1 << 16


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


def episode_flags(env_state) -> EpisodeFlags:
    """The episode flags of a (batch of) task state(s)."""
    return EpisodeFlags(terminal=env_state.terminal, outcome=env_state.outcome, invalid=env_state.invalid)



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
        return (L.ep.n < self.loop.episodes) & (L.ep.bad < 0)

    # -- action selection ----------------------------------------------------------------------
    def choose(self, params, x, phi, q, key, tau=None) -> Selection:
        """The choice from the choice values q at x: Boltzmann at temperature ``tau`` (eq. 18), or
        greedy (eqs. 4-5: argmax over the choices) when ``tau`` is None. Q(x,u), V(x) and the factors
        of ∇_θ Q(x,u) all come from the same ``params`` and q (the reference stores them together at
        selection: oldQ, oldV, old_grad)."""
        i = jnp.argmax(q).astype(jnp.int32) if tau is None else boltzmann(key, q, tau)
        u = self.aset.control(params, i)
        q_sa, dq, rest = self.aset.value_factors(params, q, i, u)
        return Selection(choice=Choice(i=i, u=u, phi=phi, q=q_sa, v=jnp.max(q), g_dq=dq, g_rest=rest),
                         exe=self.aset.begin(params, i, self.env.cp(x), phi, x))

    @staticmethod
    def tau(h: Hyper, episode):
        """The Boltzmann temperature of episode ``episode``."""
        return decayed(h.tau0, h.tau_decay, h.tau_min, episode)

    def _first_action(self, L: LearnerState, x, key, episode) -> LearnerState:
        """Learner-side start of an episode at observation x: zero trace, counters, first choice.
        (The env side, reset and ``start_action``, is the caller's.)"""
        phi = self.aset.features(x)
        q = self.aset.choice_values(L.agent.params, phi)
        sel = self.choose(L.agent.params, x, phi, q, key, self.tau(L.agent.hyper, episode))
        return L.replace(
            agent=L.agent.replace(trace=jax.tree.map(jnp.zeros_like, L.agent.trace)), x=x, choice=sel.choice,
            action=Action(exe=sel.exe, R=jnp.float32(0.0), waiting=jnp.bool_(False)),
            ep=L.ep.replace(over=jnp.bool_(False), n=jnp.int32(episode), ret=jnp.float32(0.0), steps=jnp.int32(0)))

    def init_learner(self, key, h: Hyper | None = None, padding=False) -> Carry:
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
            agent=Agent(params=params, trace=jax.tree.map(jnp.zeros_like, params), hyper=h, key=key),
            choice=Choice(i=i32(0), u=self.aset.control(params, i32(0)), phi=phi0, q=f32(0), v=f32(0), g_dq=dq0,
                          g_rest=rest0),
            action=Action(exe=self.aset.begin(params, i32(0), self.env.cp(x0), phi0, x0), R=f32(0),
                          waiting=jnp.bool_(False)),
            ep=Episode(n=i32(0), over=jnp.bool_(False), ret=f32(0), steps=i32(0), bad=i32(-1), env_steps=i32(0)),
            x=x0, env=env0)
        E = self.loop.episodes
        L = self._first_action(L, x0, k_sel, 0)
        L = L.replace(ep=L.ep.replace(n=jnp.where(padding, E, L.ep.n).astype(i32)))
        return Carry(L, Records(returns=jnp.zeros(E, f32), lengths=jnp.zeros(E, i32), outcomes=jnp.zeros(E, jnp.int8)))

    # -- following phase: one control step ------------------------------------------------------
    def follow(self, L: LearnerState, active, masked: bool = True) -> LearnerState:
        """One control step of the running action: q^d from the execution (eqs. 9-10), one env step,
        the reward added to the action's R and to the episode's return. Changes ``x``, ``env``,
        ``action`` and ``ep`` only (``L.agent`` and ``L.choice`` may be None). Learners that wait or
        are not ``active`` stand still; ``masked=False`` leaves that to the caller."""
        env, a = self.env, L.action
        q_des = self.aset.command(a.exe, env.cp(L.x))
        env_state, r, done, x1 = env.step(L.env, q_des)
        exe = a.exe.replace(j=a.exe.j + 1)
        over = L.ep.over | done
        act_end = (exe.j >= exe.n) | (over & (not self.loop.finish_action)) | env_state.invalid
        new = L.replace(env=env_state, x=x1, action=Action(exe=exe, R=a.R + r, waiting=act_end),
                        ep=L.ep.replace(over=over, ret=L.ep.ret + r, steps=L.ep.steps + 1,
                                        env_steps=L.ep.env_steps + 1))
        return _where(active & ~a.waiting, new, L) if masked else new

    # -- decision phase: update, choose, maybe end the episode -----------------------------------
    def _update(self, L: LearnerState, flags: EpisodeFlags, due) -> Updated:
        """Peng's Q(λ) update (eq. 1) with the clip of eq. (17) and the constraints, where ``due``.

        ∇_θ Q(x_n, u_n) is the factored gradient stored at selection (with the parameters of the
        choice: with ``select_before_update`` these are stale by one update, as in the reference,
        and u_n = U_i of those parameters, so the chosen wire's own ∂Q/∂U_i is zero), its norm
        (eq. 17) comes from the factors, and the masks act on scalars: θ and the trace see one
        elementwise pass."""
        aset, lcfg, ag, c = self.aset, self.lcfg, L.agent, L.choice
        phi1 = aset.features(L.x)
        q_old = aset.choice_values(ag.params, phi1)
        v_next = jnp.max(q_old)
        if not self.loop.bootstrap_terminal:
            v_next = jnp.where(L.ep.over & flags.terminal, 0.0, v_next)
        dq, rest = c.g_dq, c.g_rest
        norm = jnp.sqrt(jnp.sum(dq * dq) * jnp.sum(c.phi * c.phi)
                        + sum(jnp.sum(r * r) for r in jax.tree.leaves(rest)))
        s = clip_scale(norm, lcfg.grad_clip)
        grad = aset.grad_tree(dq * s, c.phi, jax.tree.map(lambda r: r * s, rest))
        h, R = ag.hyper, L.action.R
        alpha = decayed(h.alpha0, h.alpha_decay, h.alpha_min, L.ep.n)
        cfg = Discount(gamma=h.gamma, lam=h.lam, trace_max=lcfg.trace_max)  # this learner's (traced) γ, λ
        target = R + h.gamma * v_next
        finite = jnp.isfinite(target - c.q) & jnp.isfinite(target - c.v) & jnp.isfinite(norm)
        update = due & ~flags.invalid & finite
        params, trace, _ = q_lambda_update(ag.params, ag.trace, grad, c.q, c.v, R, v_next, alpha, cfg, apply=update)
        # the constraints, where updated (project passes the value weights through untouched)
        params = jax.tree.map(lambda a, b: a if a is b else jnp.where(update, a, b), aset.project(params), params)
        bad = due & ~flags.invalid & ~finite & (L.ep.bad < 0)
        return Updated(params=params, trace=trace, bad_episode=jnp.where(bad, L.ep.n, L.ep.bad), phi=phi1,
                       q_old=q_old)

    def decide(self, L: LearnerState, flags: EpisodeFlags) -> Decision:
        """Update and next choice of a learner whose action has ended (``L`` without its env state,
        which the decision never needs beyond ``flags``). Where the episode ended, the choice is the
        first of the next episode (at its reset observation, trace zeroed, counters restarted), in
        the same pass."""
        aset, loop, ag = self.aset, self.loop, L.agent
        due = self.active(L) & L.action.waiting
        up = self._update(L, flags, due)
        cont = due & ~L.ep.over
        ending = due & L.ep.over & (up.bad_episode < 0)

        key, k_sel = jax.random.split(ag.key)
        key_ep, k_env, k_sel_ep = _episode_keys(key)
        x_reset = self.env.observe(self.env.reset(k_env))
        x = jnp.where(ending, x_reset, L.x)
        phi = jnp.where(ending, aset.features(x_reset), up.phi)
        episode = jnp.where(ending, L.ep.n + 1, L.ep.n)
        q_new = aset.choice_values(up.params, phi)
        if loop.select_before_update:  # stale values, except for a new episode's first choice
            sel_params = jax.tree.map(lambda a, b: jnp.where(ending, a, b), up.params, ag.params)
            q_sel_vals = jnp.where(ending, q_new, up.q_old)
        else:
            sel_params, q_sel_vals = up.params, q_new
        sel = self.choose(sel_params, x, phi, q_sel_vals, jnp.where(ending, k_sel_ep, k_sel),
                          self.tau(ag.hyper, episode))
        start = cont | ending
        zero = lambda a: jnp.where(ending, jnp.zeros_like(a), a)
        new = L.replace(
            agent=ag.replace(params=up.params, trace=jax.tree.map(zero, up.trace),
                             key=jnp.where(ending, key_ep, jnp.where(due, key, ag.key))),
            x=x, choice=_where(start, sel.choice, L.choice),
            action=Action(exe=_where(start, sel.exe, L.action.exe), R=jnp.where(due, 0.0, L.action.R),
                          waiting=L.action.waiting & ~start),
            ep=L.ep.replace(n=episode.astype(jnp.int32), over=L.ep.over & ~ending, ret=zero(L.ep.ret),
                            steps=zero(L.ep.steps), bad=up.bad_episode))
        outcome = jnp.where(flags.invalid, OUTCOME_INVALID, flags.outcome).astype(jnp.int8)
        entry = LogEntry(slot=jnp.where(ending, L.ep.n, loop.episodes), ret=L.ep.ret, length=L.ep.steps,
                         outcome=outcome)
        return Decision(learner=new, start=cont, reset=ending, env_key=k_env, entry=entry)

    @staticmethod
    def _record(rec: Records, rows, entry: LogEntry) -> Records:
        """Write log entries of learners ``rows`` (out-of-range slots are dropped)."""
        return Records(returns=rec.returns.at[rows, entry.slot].set(entry.ret, mode="drop"),
                       lengths=rec.lengths.at[rows, entry.slot].set(entry.length, mode="drop"),
                       outcomes=rec.outcomes.at[rows, entry.slot].set(entry.outcome, mode="drop"))

    def _decide_rows(self, brain: LearnerState, flags: EpisodeFlags, rec: Records, rows) -> tuple[Decision, Records]:
        """Decisions (and episode ends) of the learners ``brain`` (rows ``rows`` of the batch), and
        the records with their finished episodes written."""
        d = jax.vmap(self.decide)(brain, flags)
        return d, self._record(rec, rows, d.entry)

    def _env_after(self, env, start, reset, env_key):
        """The env side of the decisions: ``start_action`` for the next action, reset (+ start) for a
        new episode (both elementwise over the batch: no env state is gathered)."""
        where = jax.vmap(_where)
        env = where(start, jax.vmap(self.env.start_action)(env), env)
        fresh = lambda e: where(reset, jax.vmap(lambda k: self.env.start_action(self.env.reset(k)))(env_key), e)
        return jax.lax.cond(jnp.any(reset), fresh, lambda e: e, env)

    def _decide_batch(self, batch: LearnerState, rec: Records) -> Carry:
        """Decisions of every learner of the batch (action-synchronous schedule)."""
        flags = episode_flags(batch.env)
        d, rec = self._decide_rows(batch.replace(env=None), flags, rec, jnp.arange(flags.invalid.shape[0]))
        return Carry(d.learner.replace(env=self._env_after(batch.env, d.start, d.reset, d.env_key)), rec)

    def decide_slots(self, B: int) -> int:
        """Decision slots per pass of the per-step schedule: ceil(decide_fraction·B)."""
        return max(1, min(B, math.ceil(self.loop.decide_fraction * B)))

    def _decide_some(self, batch: LearnerState, rec: Records) -> Carry:
        """Per-step schedule: the waiting learners decide, G = ``decide_slots`` at a time (waiting
        ones first), their learner state gathered and scattered back (never the env state), for at
        most ``loop.decide_passes`` passes (0: until none waits).

        A waiting learner that gets no slot waits one more control step (its env is not stepped), so
        each learner's own history does not depend on G, on the passes or on the other learners.
        Nothing runs when no learner waits."""
        B = batch.action.waiting.shape[0]
        G, P = self.decide_slots(B), self.loop.decide_passes

        def pending(c: Passes):
            return jnp.any(c.waiting) & ((c.n < P) if P > 0 else True)

        def one_pass(c: Passes) -> Passes:
            batch, waiting = c.batch, c.waiting
            idx = jnp.argsort(~waiting, stable=True)[:G] if G > 1 else jnp.argmax(waiting)[None]
            take, put = slot_moves(idx, G)
            brain = jax.tree.map(take, batch.replace(env=None))
            flags = jax.tree.map(take, episode_flags(batch.env))
            d, rec = self._decide_rows(brain, flags, c.records, idx)
            scatter = lambda v: jnp.zeros((B,) + v.shape[1:], v.dtype).at[idx].set(v)
            env = self._env_after(batch.env, scatter(d.start), scatter(d.reset), scatter(d.env_key))
            batch = jax.tree.map(put, batch.replace(env=None), d.learner).replace(env=env)
            return Passes(batch=batch, records=rec, waiting=waiting.at[idx].set(False), n=c.n + 1)

        waiting = jax.vmap(self.active)(batch) & batch.action.waiting
        out = jax.lax.while_loop(pending, one_pass, Passes(batch=batch, records=rec, waiting=waiting, n=jnp.int32(0)))
        return Carry(out.batch, out.records)

    # -- schedules -------------------------------------------------------------------------------
    def iteration(self, carry: Carry) -> Carry:
        """One scan iteration: one action (sync) or one control step (async) of every learner."""
        batch, rec = carry
        active = jax.vmap(self.active)(batch)
        moving = batch.replace(agent=None, choice=None)  # θ, trace and the stored choice stay out of the loop
        if self.loop.sync_actions:
            step = jax.vmap(self.follow)
            moving = jax.lax.while_loop(lambda m: jnp.any(active & ~m.action.waiting), lambda m: step(m, active),
                                        moving)
        else:  # the stand-still select only at control steps where some learner does not move
            go = active & ~moving.action.waiting
            new = jax.vmap(lambda m, a: self.follow(m, a, masked=False))(moving, active)
            moving = jax.lax.cond(jnp.all(go), lambda n, m: n, lambda n, m: jax.vmap(_where)(go, n, m), new, moving)
        batch = moving.replace(agent=batch.agent, choice=batch.choice)
        return self._decide_batch(batch, rec) if self.loop.sync_actions else self._decide_some(batch, rec)

    def run_chunk(self, carry: Carry, iterations: int) -> Carry:
        """``iterations`` scan iterations of the whole batch (jit with ``iterations`` static), in
        consecutive micro-batches of learners where ``loop.microbatch`` asks for them (see
        :mod:`wfjax.core.batching`; each learner's results do not change)."""
        def scan(batch, rec):
            return jax.lax.scan(lambda c, _: (self.iteration(c), None), Carry(batch, rec), None, length=iterations)[0]
        return microbatched(scan, self.loop.microbatch)(*carry)
