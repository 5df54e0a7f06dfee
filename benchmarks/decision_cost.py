"""Cost of one decision of the per-step schedule and the length of the humanoid's actions (the
numbers of results/engineering.md, "Decisions").

Times ``Trainer.decide`` for one learner (jit, 200 calls, includes dispatch) and its main pieces,
and the number of control steps of every action at the standing start state.

    python -m benchmarks.decision_cost --method wfdcob --out results/bench/decision_cost_cpu.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import wfjax
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write
from wfjax.train.state import episode_flags


def ms_per_call(f, *args, n: int = 200) -> float:
    f = jax.jit(f)
    jax.block_until_ready(f(*args))
    t0 = time.perf_counter()
    for _ in range(n):
        out = f(*args)
    jax.block_until_ready(out)
    return round((time.perf_counter() - t0) / n * 1e3, 4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="jump")
    ap.add_argument("--method", default="wfdcob")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    run = wfjax.batch(f"task={a.task}", f"method={a.method}", "seeds=1")  # no run folder
    batch, _ = run.init()
    tr = run.trainer
    L = jax.tree.map(lambda v: v[0], batch.replace(env=None))
    L = L.replace(action=L.action.replace(waiting=jnp.bool_(True)))
    flags = jax.tree.map(lambda v: v[0], episode_flags(batch.env))
    rows = {"decide": ms_per_call(tr.decide, L, flags),
            "first_action": ms_per_call(lambda L: tr._first_action(L, L.x, L.agent.key, 1), L),
            "features": ms_per_call(tr.aset.features, L.x),
            "choice_values": ms_per_call(tr.aset.choice_values, L.params, L.choice.phi),
            "choose": ms_per_call(lambda L, q: tr.choose(L.params, L.x, L.choice.phi, q, L.agent.key,
                                                         tr.tau(L.agent.hyper, 3)), L,
                                  tr.aset.choice_values(L.params, L.choice.phi))}
    steps = jax.jit(jax.vmap(lambda i: tr.aset.begin(L.params, i, tr.env.cp(L.x), L.choice.phi).n))(
        jnp.arange(tr.aset.n_choices))
    steps = np.asarray(steps)
    res = {"command": "python " + " ".join(sys.argv), "machine": machine(), "ms_per_call": rows,
           "action_steps_at_start": {"mean": float(steps.mean()), "median": float(np.median(steps)),
                                     "min": int(steps.min()), "max": int(steps.max())}}
    print(json.dumps(res, indent=1))
    if a.out:
        atomic_write(a.out, json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
