"""Policy roll-outs without learning: the greedy policy of eqs. (4)-(5) (argmax over wires) or the
Boltzmann policy at a fixed temperature, one compiled ``scan`` over control steps, vmappable."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from .action_sets import Execution
from .learner import boltzmann


@chex.dataclass
class Rollout:
    env: object
    x: jax.Array
    exe: Execution
    done: jax.Array
    ret: jax.Array
    steps: jax.Array
    key: jax.Array


def make_rollout(env, aset, max_steps: int, tau=None, record=None):
    """Return ``rollout(params, key) -> (return, steps, outcome, observations, records)``.

    ``tau=None`` is the greedy policy; otherwise Boltzmann at temperature ``tau`` (may be traced,
    e.g. per learner). ``observations`` is (max_steps + 1, obs_dim); ``records`` stacks
    ``record(env_state)`` after reset and after every control step (e.g. MuJoCo ``qpos`` for
    rendering; zeros without ``record``). After the episode ends the state is frozen.
    """
    record = record or (lambda s: jnp.zeros(()))

    def choose(params, x, key):
        phi = aset.features(x)
        q = aset.choice_values(params, phi)
        i = jnp.argmax(q).astype(jnp.int32) if tau is None else boltzmann(key, q, tau)
        return aset.begin(params, i, env.cp(x), phi, x)

    def step(params, s: Rollout):
        key, k = jax.random.split(s.key)
        q_des = aset.command(s.exe, env.cp(s.x))
        es, r, done, x1 = env.step(s.env, q_des)
        exe = s.exe.replace(j=s.exe.j + 1)
        exe = jax.tree.map(lambda a, b: jnp.where(exe.j >= exe.n, a, b), choose(params, x1, k), exe)
        es = jax.tree.map(lambda a, b: jnp.where(exe.j == 0, a, b), env.start_action(es), es)
        new = Rollout(env=es, x=x1, exe=exe, done=s.done | done, ret=s.ret + r, steps=s.steps + 1, key=key)
        new = jax.tree.map(lambda a, b: jnp.where(s.done, b, a), new, s)
        return new, (new.x, record(new.env))

    def rollout(params, key):
        k_env, k_sel, key = jax.random.split(key, 3)
        es = env.reset(k_env)
        x = env.observe(es)
        s = Rollout(env=env.start_action(es), x=x, exe=choose(params, x, k_sel), done=jnp.bool_(False),
                    ret=jnp.float32(0.0), steps=jnp.int32(0), key=key)
        rec0 = record(s.env)
        s, (xs, recs) = jax.lax.scan(lambda c, _: step(params, c), s, None, length=max_steps)
        return (s.ret, s.steps, s.env.outcome, jnp.concatenate([x[None], xs], axis=0),
                jax.tree.map(lambda a, b: jnp.concatenate([a[None], b], axis=0), rec0, recs))

    return rollout
