"""The compiled training loop: every learner (seed, sweep setting) is vmapped and advanced inside one
bounded ``jax.lax.while_loop`` per chunk; the host only sees chunk boundaries.

The parts: the learner's semi-MDP step as pure functions (:mod:`.semimdp`: following, the update of
eqs. 1/17 with the constraints, the choice of eq. 18, an episode's first action), the two batch
schedules that interleave it over the batch (:mod:`.schedules`), the state records
(:mod:`.state`). :class:`Trainer` binds an env, an action set and the settings to them and owns
the chunk: :meth:`Trainer.init_learner` and :meth:`Trainer.run_chunk`.

A chunk runs at most its ``iterations`` (``run.chunk``: 1 to :data:`CHUNK_MAX`) and stops early,
after the first iteration past which no learner of the (micro-)batch is active (every episode
done, or a non-finite update): a finished learner's state is a fixed point of an iteration, so
stopping early changes no result, and a chunk never outlasts the training that is left. Its wall
time is therefore bounded by the smaller of ``iterations`` iterations and the rest of the run.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..core.batching import microbatched
from ..core.learner import Hyper, LearnerConfig, hyper
from ..core.schema import INT32_MAX, LoopConfig
from ..envs.base import EpisodeFlags
from . import schedules, semimdp
from .state import Action, Agent, Carry, Choice, Decision, Episode, LearnerState, Records, Selection

CHUNK_MAX = INT32_MAX  # iterations of one chunk at most (the loop counter is an int32)


def bounded_loop(step, busy, carry, iterations):
    """``step`` applied to ``carry`` up to ``iterations`` (an int32, may be traced) times, stopping
    as soon as ``busy(carry)`` is false (checked before every step): one ``lax.while_loop`` with an
    int32 counter. Returns (the carry, the steps taken)."""
    def more(c):
        i, carry = c
        return (i < iterations) & busy(carry)

    n, carry = jax.lax.while_loop(more, lambda c: (c[0] + 1, step(c[1])), (jnp.int32(0), carry))
    return carry, n


class Trainer:
    """Binds an env, an action set and the learner settings into pure init / chunk functions (the
    methods bind :mod:`.semimdp` and :mod:`.schedules` to them)."""

    def __init__(self, env, aset, lcfg: LearnerConfig, loop: LoopConfig):
        self.env, self.aset, self.lcfg, self.loop = env, aset, lcfg, loop

    # -- the semi-MDP step of one learner (wfjax.train.semimdp) -----------------------------------
    def active(self, L: LearnerState):
        return semimdp.active(self.loop, L)

    def choose(self, params, x, phi, q, key, tau=None, sigma=None) -> Selection:
        """:func:`.semimdp.choose` (eq. 18; greedy, eqs. 4-5, when ``tau`` is None; NAC: the mean
        refinement when ``sigma`` is None)."""
        return semimdp.choose(self.env, self.aset, params, x, phi, q, key, tau, sigma)

    @staticmethod
    def tau(h: Hyper, episode):
        return semimdp.tau(h, episode)

    def _first_action(self, L: LearnerState, x, key, episode) -> LearnerState:
        return semimdp.first_action(self.env, self.aset, L, x, key, episode)

    def follow(self, L: LearnerState, active, masked: bool = True) -> LearnerState:
        """:func:`.semimdp.follow`: one control step of the running action."""
        return semimdp.follow(self.env, self.aset, self.loop, L, active, masked)

    def decide(self, L: LearnerState, flags: EpisodeFlags) -> Decision:
        """:func:`.semimdp.decide`: update (eqs. 1, 17) and next choice (eq. 18), or the next
        episode's first choice where the episode ended."""
        return semimdp.decide(self.env, self.aset, self.lcfg, self.loop, L, flags)

    # -- the batch schedules (wfjax.train.schedules) ------------------------------------------------
    def decide_slots(self, B: int) -> int:
        return schedules.decide_slots(self.loop, B)

    def _decide_rows(self, brain: LearnerState, flags: EpisodeFlags, terms, rec: Records, rows):
        return schedules.decide_rows(self, brain, flags, terms, rec, rows)

    def _env_after(self, env, start, reset, env_key):
        return schedules.env_after(self.env, env, start, reset, env_key)

    def _decide_batch(self, batch: LearnerState, rec: Records) -> Carry:
        return schedules.decide_all(self, batch, rec)

    def _decide_some(self, batch: LearnerState, rec: Records) -> Carry:
        return schedules.decide_some(self, batch, rec)

    def iteration(self, carry: Carry) -> Carry:
        """One iteration of the schedule: one action (sync) or one control step (per-step) of every
        learner, then its decisions."""
        batch, rec = carry
        if self.loop.sync_actions:
            return self._decide_batch(schedules.follow_actions(self, batch), rec)
        return self._decide_some(schedules.follow_step(self, batch), rec)

    # -- a batch of learners and its chunk ----------------------------------------------------------
    def init_learner(self, key, h: Hyper | None = None, padding=False, nh=None) -> Carry:
        """A fresh learner with hyper-parameters ``h`` (default: the LearnerConfig's) and, for
        ``method=nac``, NAC values ``nh`` (a :class:`wfjax.core.nac.Hyper`; default: the method
        section's). A ``padding`` learner starts finished: it only fills a device shard."""
        h = hyper(self.lcfg) if h is None else h
        k_param, k_ep, key = jax.random.split(key, 3)
        k_env, k_sel = jax.random.split(k_ep)  # as semimdp.Keys' last two
        params = self.aset.init_params(k_param)
        env0 = self.env.start_action(self.env.reset(k_env))
        x0 = self.env.observe(env0)
        phi0 = self.aset.features(x0)
        f32, i32 = jnp.float32, jnp.int32
        # placeholders of the right structure; first_action fills the first episode's values
        q0 = jnp.zeros(self.aset.n_choices, f32)
        _, dq0, rest0 = self.aset.value_factors(params, q0, i32(0), self.aset.control(params, i32(0)))
        refines = self.aset.refines  # method=nac: the critic and a placeholder sample (the mean of choice 0)
        critic = self.aset.init_critic(nh) if refines else None
        sample0 = self.aset.refine(params, i32(0), phi0, key)[0] if refines else None
        L = LearnerState(
            agent=Agent(params=params, trace=jax.tree.map(jnp.zeros_like, params), hyper=h, key=key, critic=critic),
            choice=Choice(i=i32(0), u=self.aset.control(params, i32(0)), phi=phi0, q=f32(0), v=f32(0), g_dq=dq0,
                          g_rest=rest0, sample=sample0),
            action=Action(exe=self.aset.begin(params, i32(0), self.env.cp(x0), phi0, x0), R=f32(0),
                          waiting=jnp.bool_(False)),
            ep=Episode(n=i32(0), over=jnp.bool_(False), ret=f32(0), steps=i32(0), bad=i32(-1), env_steps=i32(0)),
            x=x0, env=env0)
        E = self.loop.episodes
        L = self._first_action(L, x0, k_sel, 0)
        L = L.replace(ep=L.ep.replace(n=jnp.where(padding, E, L.ep.n).astype(i32)))
        return Carry(L, Records(returns=jnp.zeros(E, f32), lengths=jnp.zeros(E, i32), outcomes=jnp.zeros(E, jnp.int8),
                                terms=jnp.zeros((E, len(self.env.reward_terms)), f32)))

    def busy(self, carry: Carry):
        """Some learner of the batch is still active (the chunk goes on)."""
        return jnp.any(jax.vmap(self.active)(carry.learners))

    def run_chunk(self, carry: Carry, iterations: int) -> Carry:
        """Up to ``iterations`` (1 to :data:`CHUNK_MAX`, static) iterations of the whole batch,
        stopping early once no learner is active (:func:`bounded_loop`; the state of a finished
        learner does not change, so the results equal those of the full count), in consecutive
        micro-batches of learners where ``loop.microbatch`` asks for them (see
        :mod:`wfjax.core.batching`; each micro-batch stops on its own; each learner's results do
        not change)."""
        if not 1 <= iterations <= CHUNK_MAX:
            raise ValueError(f"a chunk runs 1 to {CHUNK_MAX} iterations, got {iterations}")

        def chunk(batch, rec):
            return bounded_loop(self.iteration, self.busy, Carry(batch, rec), iterations)[0]
        return microbatched(chunk, self.loop.microbatch)(*carry)
