"""Device memory of the training carry per learner (θ, eligibility traces, env state, logs), which
bounds how many learners fit a card: the carry of a small batch is traced (``Batch.carry_shapes``,
the estimate ``scripts/train.py`` checks against the free memory before allocating) and its arrays
counted.

    python -m benchmarks.carry_memory --out results/bench/carry_memory.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import numpy as np

from benchmarks.bench import command_line
import wfjax
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write


def carry_bytes(overrides: list[str], batch: int) -> dict:
    """Bytes per learner of the whole carry and of its three largest leaves (1000-episode logs)."""
    carry = wfjax.batch(*overrides, f"seeds={batch}", "episodes=1000").carry_shapes(batch)  # no run folder
    leaves = [(jax.tree_util.keystr(p), x.size * np.dtype(x.dtype).itemsize / batch)
              for p, x in jax.tree_util.tree_leaves_with_path(carry)]
    top = sorted(leaves, key=lambda t: -t[1])[:3]
    return {"bytes_per_learner": round(sum(b for _, b in leaves)), "largest": {k: round(b) for k, b in top}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="crawl:wfdcob,crawl:dcob,jump:wfdcob,nav:wfdcob", help="task:method list")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    rows = {}
    for case in a.cases.split(","):
        task, method = case.split(":")
        rows[case] = r = carry_bytes([f"task={task}", f"method={method}"], a.batch)
        print(f"{case:14s} {r['bytes_per_learner'] / 1e6:7.3f} MB per learner  "
              f"(32768 learners: {r['bytes_per_learner'] * 32768 / 1e9:5.1f} GB)  largest {r['largest']}", flush=True)
    if a.out:
        atomic_write(a.out, json.dumps({"command": command_line(), "machine": machine(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
