"""What moving a deciding learner's θ and trace costs on the CPU, outside the trainer.

A stand-in for the per-step schedule's decision pass: B learners' θ and trace (float32 [B, A, F]
each; default the jump DCOB size, 40 × 900 × 300 = 2 × 43 MB, more than the L3 cache), G of them
per pass read into slots, one dense "decision" each (Q = θφ, a rank-one Q(λ)-like update of θ and
the trace, Q again) and written back; 200 passes in one compiled scan, the state donated. Ways to
move the slots:

* ``gather``: one gather / scatter per array (``a[idx]``, ``a.at[idx].set``; the trainer before
  ``wfjax.train.schedules.slot_moves``);
* ``unrolled``: the trainer's ``slot_moves`` (for rows this large and up to ``UNROLLED_SLOTS`` slots:
  G ``dynamic_slice`` row copies concatenated, G ``dynamic_update_slice`` back);
* ``loop``: the same row copies in two ``fori_loop`` s;
* ``in_cache``: the same decisions on G learners that are not part of a batch (no moves; their
  2 × G × 1.08 MB stay in the cache): the floor for the arithmetic;
* ``read_only``: the gather of θ and the trace alone, summed (no decision, no write-back).

Each rate is the best of ``--repeats``, rounds interleaved; per decision, in µs.

    python -m benchmarks.slot_moves --out results/bench/cpu2_20261220/slot_moves.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from benchmarks.bench import command_line
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write
from wfjax.train import schedules
from wfjax.train.schedules import slot_moves

PASSES = 200


def decision(theta, trace, phi):
    """Q = θφ, greedy row a, θ += 0.1 (0.5 trace + 0.3 g), trace = 0.81 (trace + g) with g = φ in row
    a, Q again: the memory traffic of a dense DCOB decision."""
    q = theta @ phi
    g = jax.nn.one_hot(jnp.argmax(q), theta.shape[0])[:, None] * phi[None]
    theta = theta + 0.1 * (0.5 * trace + 0.3 * g)
    return theta, 0.81 * (trace + g), theta @ phi


def gather(idx, G):
    return (lambda x: x[idx]), (lambda x, v: x.at[idx].set(v))


def unrolled(idx, G):
    return slot_moves(idx, G)  # the trainer's own (θ's rows are large: row copies up to UNROLLED_SLOTS)


def loop(idx, G):
    def take(x):
        buf = jnp.zeros((G,) + x.shape[1:], x.dtype)
        return jax.lax.fori_loop(0, G, lambda k, b: b.at[k].set(x[idx[k]]), buf)

    def put(x, v):
        return jax.lax.fori_loop(0, G, lambda k, y: jax.lax.dynamic_update_index_in_dim(y, v[k], idx[k], 0), x)
    return take, put


MOVES = {"gather": gather, "unrolled": unrolled, "loop": loop}


def chunk(variant: str, B: int, G: int):
    """The compiled 200 passes of ``variant`` (state donated)."""
    def one_pass(theta, trace, phi, k):
        idx = (jnp.arange(G) * 7 + k) % B  # G distinct learners, a different set each pass
        if variant == "in_cache":
            t, e, q = jax.vmap(decision)(theta, trace, phi[:G])
            return t, e, q.sum()
        take, put = MOVES.get(variant, gather)(idx, G)
        if variant == "read_only":
            return theta, trace, take(theta).sum() + take(trace).sum()
        t, e, q = jax.vmap(decision)(take(theta), take(trace), phi[idx])
        return put(theta, t), put(trace, e), q.sum()

    def run(theta, trace, phi):
        def step(c, k):
            t, e, s = c
            t, e, q = one_pass(t, e, phi, k)
            return (t, e, s + q), None
        if variant == "in_cache":
            theta, trace = theta[:G], trace[:G]
        return jax.lax.scan(step, (theta, trace, jnp.float32(0)), jnp.arange(PASSES))[0]
    return jax.jit(run, donate_argnums=() if variant == "in_cache" else (0, 1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.slot_moves", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=40)
    ap.add_argument("--slots", type=int, default=5, help="G (the trainer's ceil(0.125 B) at 40)")
    ap.add_argument("--shape", default="900,300", help="A,F of θ (jump DCOB: 900 actions × 300 features)")
    ap.add_argument("--variants", default="gather,unrolled,loop,in_cache,read_only")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--unrolled-slots", type=int, default=None,
                    help="the trainer's UNROLLED_SLOTS for this run (default: as committed)")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    if a.unrolled_slots is not None:
        schedules.UNROLLED_SLOTS = a.unrolled_slots
    A, F = (int(v) for v in a.shape.split(","))
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    theta0 = jax.random.normal(k1, (a.batch, A, F), jnp.float32)
    phi = jax.random.uniform(k2, (a.batch, F), jnp.float32)
    fns = {v: chunk(v, a.batch, a.slots) for v in a.variants.split(",")}
    rows = []
    for r in range(a.rounds):
        for v, f in fns.items():
            best = float("inf")
            for _ in range(a.repeats + (r == 0)):  # round 0: one untimed call compiles
                theta, trace = theta0 + 0, theta0 * 0.1
                jax.block_until_ready((theta, trace))
                t0 = time.perf_counter()
                jax.block_until_ready(f(theta, trace, phi))
                best = min(best, time.perf_counter() - t0)
            row = {"round": r, "variant": v, "us_per_decision": round(best / PASSES / a.slots * 1e6, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(a.out, json.dumps({"command": command_line(), "machine": machine(), "batch": a.batch,
                                        "slots": a.slots, "unrolled_slots": schedules.UNROLLED_SLOTS, "shape": [A, F], "passes": PASSES, "rows": rows,
                                        "date": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
