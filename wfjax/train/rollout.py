"""Policy roll-outs without learning: the greedy policy of eqs. (4)-(5) (argmax over the choices) or
the Boltzmann policy of eq. (18) at a fixed temperature, stepped by the trainer's own following step
and choice (:meth:`Trainer.follow`, :meth:`Trainer.choose`): one compiled ``scan`` over control
steps per episode, and :func:`rollouts`, the one batched (vmapped, jitted, micro-batched) form that
training's map, the evaluation and the videos use."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.batching import chunk_size, microbatched
from .state import Action, Episode, LearnerState
from .trainer import Trainer


class Episodes(NamedTuple):
    """Roll-outs: one row per learner (and episode)."""

    returns: Any  # undiscounted return
    steps: Any  # control steps
    outcomes: Any  # OUTCOME_* code of the final env state
    observations: Any  # (..., max_steps + 1, obs_dim): x after reset and after every control step (or None)
    records: Any  # ``record(env state)`` at the same times (or None)
    terms: Any = None  # reward term name -> its sum over the episode (an env with ``reward_terms``; else None)


def episode(trainer: Trainer, params, key, max_steps: int, tau=None, record=None) -> Episodes:
    """One episode of the policy of ``params`` (unbatched): greedy when ``tau`` is None, else
    Boltzmann at temperature ``tau`` (may be traced, e.g. per learner). A new action is chosen
    at x as soon as the running one ends; once the episode has ended the state is frozen.
    ``records`` stacks ``record(env_state)`` after reset and after every control step (e.g. MuJoCo
    ``qpos`` for rendering; zeros without ``record``); ``terms``: each reward term's episode sum, read
    from the final env state of an env that names its ``reward_terms``."""
    env, aset = trainer.env, trainer.aset
    record = record or (lambda s: jnp.zeros(()))
    where = lambda c, a, b: jax.tree.map(lambda u, v: jnp.where(c, u, v), a, b)

    def begin(x, k):
        phi = aset.features(x)
        return trainer.choose(params, x, phi, aset.choice_values(params, phi), k, tau).exe

    def step(c, _):
        L, key = c
        key, k = jax.random.split(key)
        L = trainer.follow(L, ~L.ep.over)
        ended = L.action.waiting
        L = L.replace(env=where(ended, env.start_action(L.env), L.env),
                      action=L.action.replace(exe=where(ended, begin(L.x, k), L.action.exe), waiting=jnp.bool_(False)))
        return (L, key), (L.x, record(L.env))

    k_env, k_sel, key = jax.random.split(key, 3)
    es = env.reset(k_env)
    x = env.observe(es)
    f32, i32, no = jnp.float32, jnp.int32, jnp.bool_(False)
    L = LearnerState(agent=None, choice=None, x=x, env=env.start_action(es),
                     action=Action(exe=begin(x, k_sel), R=f32(0), waiting=no),
                     ep=Episode(n=i32(0), over=no, ret=f32(0), steps=i32(0), bad=i32(-1), env_steps=i32(0)))
    rec0 = record(L.env)
    (L, _), (xs, recs) = jax.lax.scan(step, (L, key), None, length=max_steps)
    names = env.reward_terms  # the env state keeps each term's episode sum (docs/tasks.md)
    return Episodes(returns=L.ep.ret, steps=L.ep.steps, outcomes=L.env.outcome,
                    observations=jnp.concatenate([x[None], xs], axis=0),
                    records=jax.tree.map(lambda a, b: jnp.concatenate([a[None], b], axis=0), rec0, recs),
                    terms={n: L.env.terms[n] for n in names} if names else None)


def batched(trainer: Trainer, episodes: int, max_steps: int, greedy: bool = True, observations: bool = False,
            record=None):
    """The jitted batched roll-out ``(params, keys, taus) -> Episodes`` behind :func:`rollouts`
    (``keys`` (n, episodes, 2); ``taus`` (n,) float32, ignored when ``greedy``). The learners ×
    episodes stepped at once stay within ``trainer.loop.microbatch`` (see :mod:`wfjax.core.batching`)."""
    cap = trainer.loop.microbatch
    inner = chunk_size(episodes, cap)

    def learner(p, ks, tau):
        one = lambda k: episode(trainer, p, k, int(max_steps), None if greedy else tau, record)
        out = microbatched(jax.vmap(one), cap)(ks)
        return out._replace(observations=out.observations if observations else None,
                            records=out.records if record is not None else None)

    return jax.jit(microbatched(jax.vmap(learner), max(1, cap // inner) if cap else 0))


def compile_rollouts(trainer: Trainer, params, keys, max_steps: int, greedy: bool = True,
                     observations: bool = False, record=None):
    """:func:`batched` compiled ahead of time for the shapes of ``params`` and ``keys`` (arrays or
    ``jax.ShapeDtypeStruct``), e.g. in a background thread while training runs; pass the result
    to :func:`rollouts` as ``compiled``."""
    fn = batched(trainer, keys.shape[1], max_steps, greedy, observations, record)
    return fn.lower(params, keys, jax.ShapeDtypeStruct((keys.shape[0],), jnp.float32)).compile()


def rollouts(trainer: Trainer, params, keys, max_steps: int, taus=None, observations: bool = False,
             record=None, compiled=None) -> Episodes:
    """Episodes of every learner: ``params`` batched over n learners, ``keys`` (n, E, 2) one key
    per learner and episode; greedy when ``taus`` is None, else Boltzmann at each learner's
    ``taus[s]``. Returns numpy :class:`Episodes` of shape (n, E, ...), with the observations when
    ``observations`` and the records when ``record`` is given (else None); ``compiled`` (from
    :func:`compile_rollouts` with the same arguments) skips tracing and compiling."""
    fn = compiled or batched(trainer, keys.shape[1], max_steps, taus is None, observations, record)
    t = jnp.zeros(keys.shape[0], jnp.float32) if taus is None else jnp.asarray(taus, jnp.float32)
    return jax.tree.map(np.asarray, fn(params, keys, t))
