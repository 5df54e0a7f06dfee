"""Ways to move the per-step schedule's deciding learners on the CPU, measured against the trainer's
own ``Trainer._decide_some`` (the numbers behind issue 12's "decision cost" notes in
results/history.md).

* ``gather``: the trainer's passes with the slots moved by one gather / scatter per leaf (the
  default before the unrolled row copies of ``wfjax.train.schedules.slot_moves``, and still the way
  above ``UNROLLED_SLOTS`` slots).

* ``sequential``: the waiting learners decide one at a time in one ``while_loop``, each reading its
  row of the batch with ``dynamic_slice`` and writing it back with ``dynamic_update_slice`` (no
  gather/scatter of G slots, no slot left idle, one env pass at the end) — in the hope that XLA
  updates θ and the trace in place.
* ``switch``: the trainer's passes, but each pass takes the smallest of the slot counts 1, 2, 4, …, G
  that holds the learners still waiting (``lax.switch`` over one pass per size), so fewer idle
  slots are computed.

Every learner's decisions are the same in all three (each learner decides once per control step,
in index order; its history does not depend on the slots). Rounds are interleaved and each rate is
the best of ``--repeats`` timed chunks.

    python -m benchmarks.decide_schedules --task jump --methods dcob,wfdcob --batch 40 --rounds 2 \
        --out results/bench/cpu2_20261220/decide_schedules.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from benchmarks.bench import command_line, trainer_rate
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write
from wfjax.train import schedules
from wfjax.train.schedules import Passes
from wfjax.train.state import Carry, episode_flags, episode_terms
from wfjax.train.trainer import Trainer

DEFAULT = Trainer._decide_some


def sequential(self: Trainer, batch, rec) -> Carry:
    """The waiting learners (at most G·P with a pass limit P) decide one by one, in index order."""
    B = batch.action.waiting.shape[0]
    G, P = self.decide_slots(B), self.loop.decide_passes
    waiting = jax.vmap(self.active)(batch) & batch.action.waiting
    order = jnp.argsort(~waiting, stable=True)
    n = jnp.sum(waiting) if P == 0 else jnp.minimum(jnp.sum(waiting), G * P)
    flags = episode_flags(batch.env)
    terms = episode_terms(batch.env, self.env.reward_terms)
    key_shape = jax.eval_shape(lambda: jax.random.PRNGKey(0)).shape

    def one(c):
        k, brains, rec, start, reset, keys = c
        i = order[k]
        take = lambda a: jax.lax.dynamic_slice_in_dim(a, i, 1)  # noqa: E731
        put = lambda a, v: jax.lax.dynamic_update_slice_in_dim(a, v, i, 0)  # noqa: E731
        d, rec = self._decide_rows(jax.tree.map(take, brains), jax.tree.map(take, flags), take(terms), rec, i[None])
        return (k + 1, jax.tree.map(put, brains, d.learner), rec, put(start, d.start), put(reset, d.reset),
                put(keys, d.env_key))

    none = jnp.zeros(B, bool)
    init = (jnp.int32(0), batch.replace(env=None), rec, none, none, jnp.zeros((B, *key_shape), jnp.uint32))
    _, brains, rec, start, reset, keys = jax.lax.while_loop(lambda c: c[0] < n, one, init)
    return Carry(brains.replace(env=self._env_after(batch.env, start, reset, keys)), rec)


def switch(self: Trainer, batch, rec) -> Carry:
    """The trainer's passes with the slot count of each pass fitted to the learners still waiting."""
    B = batch.action.waiting.shape[0]
    G, P = self.decide_slots(B), self.loop.decide_passes
    sizes = sorted({min(2 ** k, G) for k in range(max(1, math.ceil(math.log2(G))) + 1)})

    def make_pass(g):
        def one_pass(c: Passes) -> Passes:
            idx = jnp.argsort(~c.waiting, stable=True)[:g]
            take = lambda a: a[idx]  # noqa: E731
            d, rec = self._decide_rows(jax.tree.map(take, c.batch.replace(env=None)),
                                       jax.tree.map(take, episode_flags(c.batch.env)),
                                       take(episode_terms(c.batch.env, self.env.reward_terms)), c.records, idx)
            scatter = lambda v: jnp.zeros((B,) + v.shape[1:], v.dtype).at[idx].set(v)  # noqa: E731
            env = self._env_after(c.batch.env, scatter(d.start), scatter(d.reset), scatter(d.env_key))
            new = jax.tree.map(lambda a, v: a.at[idx].set(v), c.batch.replace(env=None), d.learner)
            return Passes(batch=new.replace(env=env), records=rec, waiting=c.waiting.at[idx].set(False), n=c.n + 1)
        return one_pass

    passes, bounds = [make_pass(g) for g in sizes], jnp.asarray(sizes[:-1])
    pending = lambda c: jnp.any(c.waiting) & ((c.n < P) if P > 0 else True)  # noqa: E731
    step = lambda c: jax.lax.switch(jnp.searchsorted(bounds, jnp.sum(c.waiting)), passes, c)  # noqa: E731
    waiting = jax.vmap(self.active)(batch) & batch.action.waiting
    out = jax.lax.while_loop(pending, step, Passes(batch=batch, records=rec, waiting=waiting, n=jnp.int32(0)))
    return Carry(out.batch, out.records)


# variant: (the decision phase, schedules.UNROLLED_SLOTS while it runs)
UNROLLED = schedules.UNROLLED_SLOTS
VARIANTS = {"default": (DEFAULT, UNROLLED), "gather": (DEFAULT, 0), "sequential": (sequential, UNROLLED),
            "switch": (switch, UNROLLED)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.decide_schedules", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="jump", choices=["jump", "crawl"])
    ap.add_argument("--methods", default="dcob,wfdcob")
    ap.add_argument("--batch", type=int, default=40)
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds over the variants")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    rows = []
    try:
        for r in range(a.rounds):
            for m in a.methods.split(","):
                for v in a.variants.split(","):
                    Trainer._decide_some, schedules.UNROLLED_SLOTS = VARIANTS[v]
                    t = trainer_rate([f"task={a.task}", f"method={m}", "physics=mujoco"], a.batch, a.iterations,
                                     a.repeats)
                    row = {"round": r, "method": m, "variant": v, "control_steps_per_s": t["control_steps_per_s"],
                           "compile_s": t["compile_s"]}
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    finally:
        Trainer._decide_some, schedules.UNROLLED_SLOTS = DEFAULT, UNROLLED
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(a.out, json.dumps({"command": command_line(), "machine": machine(), "task": a.task,
                                        "batch": a.batch, "iterations": a.iterations, "repeats": a.repeats,
                                        "rows": rows, "date": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
