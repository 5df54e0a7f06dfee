"""Where the trainer's time goes beyond the bare env (per-step schedule): the full trainer, the
trainer with the decision phase disabled (actions never end: following only), with every learner
given a decision slot (``loop.decide_fraction=1``), and the bare env holding its pose or doing
random DCOB-style motions (``benchmarks.bench.raw_env_rate``).

    python -m benchmarks.overhead_breakdown --task jump --method wfdcob --batch 10 \
        --out results/bench/overhead_breakdown_cpu.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax.numpy as jnp

from wfjax.train import trainer as training
from benchmarks.bench import raw_env_rate, trainer_rate
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="jump")
    ap.add_argument("--method", default="wfdcob")
    ap.add_argument("--batch", type=int, default=10)
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    ov = [f"task={a.task}", f"method={a.method}"]
    rows = {}
    t = trainer_rate(ov, a.batch, a.iterations)
    env = t.pop("env")
    rows["trainer"] = t
    rows["trainer_all_slots"] = {k: v for k, v in trainer_rate(ov + ["loop.decide_fraction=1.0"], a.batch,
                                                                a.iterations).items() if k != "env"}
    original = training.Trainer._decide_some
    training.Trainer._decide_some = lambda self, b, r: training.Carry(
        b.replace(action=b.action.replace(waiting=jnp.zeros_like(b.action.waiting))), r)
    try:
        rows["following_only"] = {k: v for k, v in trainer_rate(ov, a.batch, a.iterations).items() if k != "env"}
    finally:
        training.Trainer._decide_some = original
    rows["bare_env"] = raw_env_rate(env, a.batch, a.iterations, motion="hold")
    rows["bare_env_random_motions"] = raw_env_rate(env, a.batch, a.iterations, motion="random")
    for k, v in rows.items():
        print(f"{k:18s} {v['control_steps_per_s']:10.1f} control steps/s")
    if a.out:
        atomic_write(a.out, json.dumps({"machine": machine(), "args": vars(a) | {"out": str(a.out)}, "rows": rows},
                                       indent=1))


if __name__ == "__main__":
    main()
