"""The semi-MDP step of one learner, as pure functions of the env, the action set, the learner
settings and the loop options: one RL step = one action.

* :func:`follow`: one control step of the running action (DCOB's trajectory following: q^d from
  the execution, eqs. 9-10), its reward added to the action's R;
* :func:`update`: Peng's Q(λ) (eq. 1) with the gradient clip of eq. (17) and the constraints of
  the action set (WF-DCOB), at the state x' where the action ended;
* :func:`choose`: the next action at x, Boltzmann at temperature τ (eq. 18) or greedy (eqs. 4-5);
* :func:`first_action`: the learner side of an episode's start (trace zeroed, counters restarted,
  first choice);
* :func:`decide`: a decision, composed of the above: update at x', then the next choice, made at x'
  where the episode goes on and at the next episode's reset observation where it ended;
* ``method=nac`` (an action set that ``refines``): :func:`choose` also draws the actor's refinement
  z (its key split from the choice's, σ of the choice's episode) and runs u = S_i(z); :func:`update`
  also accumulates the LSTD-Q(λ) statistics of the action (its R, γ, φ(x') and the ψ of the stored
  sample); :func:`improve` is the natural-gradient step of a learner whose ``update_every``-th
  action that was, which the batch schedules run after the decisions (:mod:`.schedules`).

Semantics (documented choices): γ once per action; terminal states (goal, leaving the map, falls)
bootstrap with V = 0 by default; time limits bootstrap from V(x'). The next action is chosen with
the parameters *after* the update, so Q_n(x_n, u_n) and V_n(x_n) in eq. (1) are exactly the values
at selection time. ∇_θ Q_n(x_n, u_n) is taken at selection too (as the reference's ``old_grad``),
with the parameters the choice was made with. Reference options (:class:`wfjax.core.schema.LoopConfig`;
the reference's order and episode ends: docs/algorithms.md#update-order, #episode-ends):
``finish_action`` (after the episode-end signal the running action keeps going, its rewards still
count), ``bootstrap_terminal`` (keep V(x') at terminal states) and ``select_before_update``
(choose with the pre-update parameters, so the stored values are stale by one update).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..core import nac
from ..core.learner import Discount, Hyper, LearnerConfig, boltzmann, clip_scale, decayed, q_lambda_update
from ..core.schema import LoopConfig
from ..envs.base import OUTCOME_INVALID, EpisodeFlags
from .state import Action, Choice, Decision, LearnerState, LogEntry, Selection, Updated, select


def active(loop: LoopConfig, L: LearnerState):
    """The learner still trains: episodes left, control steps left (``loop.env_steps``) and no
    non-finite update yet."""
    more = (L.ep.n < loop.episodes) & (L.ep.bad < 0)
    return more if loop.env_steps is None else more & (L.ep.env_steps < loop.env_steps)


def tau(h: Hyper, episode):
    """The Boltzmann temperature of episode ``episode`` (eq. 18's τ, decayed per episode)."""
    return decayed(h.tau0, h.tau_decay, h.tau_min, episode)


def sigma(critic, episode):
    """The actor's exploration noise σ of episode ``episode`` (``method=nac``; None without a critic)."""
    if critic is None:
        return None
    h = critic.hyper
    return nac.sigma_schedule(h.sigma0, h.sigma_decay, h.sigma_min, episode)


def choose(env, aset, params, x, phi, q, key, tau=None, sigma=None) -> Selection:
    """The choice from the choice values q at x: Boltzmann at temperature ``tau`` (eq. 18), or
    greedy (eqs. 4-5: argmax over the choices) when ``tau`` is None. Q(x,u), V(x) and the factors
    of ∇_θ Q(x,u) all come from the same ``params`` and q (the reference stores them together at
    selection: oldQ, oldV, old_grad); the execution starts at step 0 from x.

    An action set that ``refines`` (NAC) splits the key into the choice's and the refinement's, draws
    z ~ N(W_i φ(x), σ² I) (the mean where ``sigma`` is None: the greedy action, nac.greedy), stores
    its sample with the choice and runs u = S_i(z)."""
    if not aset.refines:
        i = jnp.argmax(q).astype(jnp.int32) if tau is None else boltzmann(key, q, tau)
        u = aset.control(params, i)
        q_sa, dq, rest = aset.value_factors(params, q, i, u)
        return Selection(choice=Choice(i=i, u=u, phi=phi, q=q_sa, v=jnp.max(q), g_dq=dq, g_rest=rest),
                         exe=aset.begin(params, i, env.cp(x), phi, x))
    k_i, k_z = jax.random.split(key)
    i = jnp.argmax(q).astype(jnp.int32) if tau is None else boltzmann(k_i, q, tau)
    smp, u = aset.refine(params, i, phi, k_z, sigma)
    q_sa, dq, rest = aset.value_factors(params, q, i, u)
    return Selection(choice=Choice(i=i, u=u, phi=phi, q=q_sa, v=jnp.max(q), g_dq=dq, g_rest=rest, sample=smp),
                     exe=aset.execute(u, i, env.cp(x), phi))


def fresh_critic(critic):
    """An episode's start for the actor-critic: the critic's trace zeroed (the statistics and count stay)."""
    if critic is None:
        return None
    return critic._replace(stats=critic.stats._replace(e=jnp.zeros_like(critic.stats.e)))


def fresh_action(exe) -> Action:
    """A just-chosen action: its execution from step 0, nothing gathered."""
    return Action(exe=exe, R=jnp.float32(0.0), waiting=jnp.bool_(False))


def first_action(env, aset, L: LearnerState, x, key, episode) -> LearnerState:
    """Learner-side start of episode ``episode`` at observation x: zero trace, counters, first
    choice (eq. 18 at the episode's temperature). The env side, reset and ``start_action``, is the
    caller's."""
    phi = aset.features(x)
    q = aset.choice_values(L.agent.params, phi)
    sel = choose(env, aset, L.agent.params, x, phi, q, key, tau(L.agent.hyper, episode), sigma(L.agent.critic, episode))
    return L.replace(
        agent=L.agent.replace(trace=jax.tree.map(jnp.zeros_like, L.agent.trace), critic=fresh_critic(L.agent.critic)),
        x=x, choice=sel.choice,
        action=fresh_action(sel.exe),
        ep=L.ep.replace(over=jnp.bool_(False), n=jnp.int32(episode), ret=jnp.float32(0.0), steps=jnp.int32(0)))


def follow(env, aset, loop: LoopConfig, L: LearnerState, active, masked: bool = True) -> LearnerState:
    """One control step of the running action (trajectory following): q^d from the execution
    (eqs. 9-10), one env step, the reward added to the action's R and to the episode's return. The
    action ends when its trajectory is done, when the episode ended (unless ``finish_action``) or
    when the env state became invalid. Changes ``x``, ``env``, ``action`` and ``ep`` only
    (``L.agent`` and ``L.choice`` may be None). Learners that wait or are not ``active`` stand
    still; ``masked=False`` leaves that to the caller."""
    a = L.action
    q_des = aset.command(a.exe, env.cp(L.x))
    env_state, r, done, x1 = env.step(L.env, q_des)
    exe = a.exe.replace(j=a.exe.j + 1)
    over = L.ep.over | done
    act_end = (exe.j >= exe.n) | (over & (not loop.finish_action)) | env_state.invalid
    new = L.replace(env=env_state, x=x1, action=Action(exe=exe, R=a.R + r, waiting=act_end),
                    ep=L.ep.replace(over=over, ret=L.ep.ret + r, steps=L.ep.steps + 1,
                                    env_steps=L.ep.env_steps + 1))
    return select(active & ~a.waiting, new, L) if masked else new


def update(aset, lcfg: LearnerConfig, loop: LoopConfig, L: LearnerState, flags: EpisodeFlags, due) -> Updated:
    """Peng's Q(λ) update (eq. 1) at x' = ``L.x`` with the clip of eq. (17) and the constraints,
    where ``due`` (and the env state is valid and the TD errors finite; a non-finite one marks the
    episode in ``bad_episode`` instead).

    The target is R + γ V(x'), V(x') = max_i q_i(x') under the θ before the update, 0 at a terminal
    state unless ``bootstrap_terminal``. ∇_θ Q(x_n, u_n) is the factored gradient stored at selection
    (with the parameters of the choice: with ``select_before_update`` these are stale by one update,
    as in the reference, and u_n = U_i of those parameters, so the chosen wire's own ∂Q/∂U_i is
    zero), its norm (eq. 17) comes from the factors, and the masks act on scalars: θ and the trace
    see one elementwise pass.

    With a critic (``method=nac``), the same masks gate one LSTD-Q(λ) step of the action (Peters &
    Schaal 2008, Table 1): features [φ(x_n); ψ_n] and [φ(x'); 0], ψ_n of the sample stored at the
    choice, reward R, discount γ (0 where V(x') is: a terminal state unless ``bootstrap_terminal``);
    or, with ``critic=td``, one step of the incremental critic (Bhatnagar et al. 2009, Algorithm 3)."""
    ag, c = L.agent, L.choice
    phi1 = aset.features(L.x)
    q_old = aset.choice_values(ag.params, phi1)
    v_next = jnp.max(q_old)
    if not loop.bootstrap_terminal:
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
    apply = due & ~flags.invalid & finite
    params, trace, _ = q_lambda_update(ag.params, ag.trace, grad, c.q, c.v, R, v_next, alpha, cfg, apply=apply)
    params = select(apply, aset.project(params), params)  # the constraints (the value weights pass untouched)
    bad = due & ~flags.invalid & ~finite & (L.ep.bad < 0)
    critic = ag.critic
    if critic is not None:
        discount = h.gamma if loop.bootstrap_terminal else jnp.where(L.ep.over & flags.terminal, 0.0, h.gamma)
        psi = nac.sample_features(c.sample, ag.params.W, c.i, c.phi)
        stats = nac.accumulate(critic.stats, c.phi, psi, R, discount, phi1, aset.critic_lam, c.sample.sigma,
                               aset.critic_step, aset.advantage_step)
        critic = critic._replace(stats=select(apply, stats, critic.stats), count=critic.count + apply.astype(jnp.int32))
    return Updated(params=params, trace=trace, bad_episode=jnp.where(bad, L.ep.n, L.ep.bad), phi=phi1,
                   q_old=q_old, critic=critic)


def improve(aset, L: LearnerState) -> LearnerState:
    """``method=nac``: the actor step of a learner whose ``update_every``-th action was just
    accumulated (Table 1 of Peters & Schaal 2008): W ← W + actor_step·w with w = F⁻¹∇J the
    compatible weights of the LSTD solution, then the statistics forgotten by β = ``forget``; the
    count restarts. Elsewhere nothing changes. A non-finite w leaves W as it is and marks the
    learner's running episode as its first non-finite update (``bad_episode``)."""
    ag, cr = L.agent, L.agent.critic
    due = cr.count >= aset.update_every
    W, stats, _, w = nac.actor_update(ag.params.W, cr.stats, cr.hyper.actor_step, aset.forget, aset.ridge)
    ok = jnp.all(jnp.isfinite(w)) & jnp.all(jnp.isfinite(W))
    take = due & ok
    critic = cr._replace(stats=select(take, stats, cr.stats), count=jnp.where(due, 0, cr.count))
    bad = due & ~ok & (L.ep.bad < 0)
    return L.replace(agent=ag.replace(params=ag.params._replace(W=jnp.where(take, W, ag.params.W)), critic=critic),
                     ep=L.ep.replace(bad=jnp.where(bad, L.ep.n, L.ep.bad)))


def improve_due(aset, L: LearnerState):
    """The learner's actor step is due (:func:`improve`)."""
    return L.agent.critic.count >= aset.update_every


class Keys(NamedTuple):
    """The keys of one decision, split from the learner's key."""

    goes_on: jax.Array  # the learner's next key where the episode goes on
    choice: jax.Array  # the next choice's key where it goes on
    new_episode: jax.Array  # the learner's next key where a new episode begins
    env: jax.Array  # the new episode's env reset
    first_choice: jax.Array  # its first choice

    @staticmethod
    def split(key) -> Keys:
        key, k_sel = jax.random.split(key)
        key_ep, k_ep = jax.random.split(key)
        return Keys(key, k_sel, key_ep, *jax.random.split(k_ep))


class At(NamedTuple):
    """Where and when the next action is chosen."""

    x: jax.Array
    phi: jax.Array  # φ(x)
    episode: jax.Array  # the episode it belongs to (its temperature, eq. 18)
    key: jax.Array


def decide(env, aset, lcfg: LearnerConfig, loop: LoopConfig, L: LearnerState, flags: EpisodeFlags) -> Decision:
    """Update and next choice of a learner whose action has ended (``L`` without its env state,
    which the decision never needs beyond ``flags``); nothing changes unless ``active`` and waiting.

    Composed of: :func:`update` at x' (eqs. 1, 17, constraints); the point of the next choice, x'
    where the episode goes on, else the next episode's reset observation; :func:`choose` there
    (eq. 18); then one select per record: ``choice`` and ``action`` take the new choice where an
    action starts, ``agent``, ``x`` and ``ep`` the next episode's start (trace zeroed, counters
    restarted) where the episode ended. The ended episode's return, length and outcome come back
    as a log entry."""
    ag, ep = L.agent, L.ep
    due = active(loop, L) & L.action.waiting
    up = update(aset, lcfg, loop, L, flags, due)
    cont = due & ~ep.over  # the episode goes on
    ending = due & ep.over & (up.bad_episode < 0)  # a new episode begins (not after a non-finite update)
    start = cont | ending  # a next action begins

    keys = Keys.split(ag.key)
    x_reset = env.observe(env.reset(keys.env))
    at = select(ending, At(x=x_reset, phi=aset.features(x_reset), episode=ep.n + 1, key=keys.first_choice),
                At(x=L.x, phi=up.phi, episode=ep.n, key=keys.choice))
    q_new = aset.choice_values(up.params, at.phi)
    sig = sigma(up.critic, at.episode)  # NAC: the actor's σ of the choice's episode (W never changes in an update)
    if loop.select_before_update:  # stale values, except for a new episode's first choice
        sel = choose(env, aset, select(ending, up.params, ag.params), at.x, at.phi, select(ending, q_new, up.q_old),
                     at.key, tau(ag.hyper, at.episode), sig)
    else:
        sel = choose(env, aset, up.params, at.x, at.phi, q_new, at.key, tau(ag.hyper, at.episode), sig)

    goes_on = L.replace(
        agent=ag.replace(params=up.params, trace=up.trace, key=select(due, keys.goes_on, ag.key), critic=up.critic),
        action=L.action.replace(R=select(due, jnp.float32(0.0), L.action.R)),
        ep=ep.replace(bad=up.bad_episode))
    restarted = goes_on.replace(
        agent=goes_on.agent.replace(trace=jax.tree.map(jnp.zeros_like, up.trace), key=keys.new_episode,
                                    critic=fresh_critic(up.critic)),
        ep=goes_on.ep.replace(n=at.episode, over=jnp.bool_(False), ret=jnp.zeros_like(ep.ret),
                              steps=jnp.zeros_like(ep.steps)))
    new = L.replace(
        agent=select(ending, restarted.agent, goes_on.agent), x=at.x,  # x' or the reset observation
        ep=select(ending, restarted.ep, goes_on.ep),
        choice=select(start, sel.choice, L.choice),
        action=select(start, fresh_action(sel.exe), goes_on.action))
    return Decision(learner=new, start=cont, reset=ending, env_key=keys.env, entry=log_entry(loop, L, flags, ending))


def log_entry(loop: LoopConfig, L: LearnerState, flags: EpisodeFlags, ending) -> LogEntry:
    """The ended episode's row of the records (slot = ``loop.episodes``, dropped, where none ended):
    return, length and outcome (:data:`OUTCOME_INVALID` where the env state became invalid)."""
    outcome = jnp.where(flags.invalid, OUTCOME_INVALID, flags.outcome).astype(jnp.int8)
    return LogEntry(slot=jnp.where(ending, L.ep.n, loop.episodes), ret=L.ep.ret, length=L.ep.steps, outcome=outcome)
