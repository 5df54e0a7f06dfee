"""``scripts/make_basis.py``: generate and save humanoid basis-function sets with their provenance."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from ..core import basis, ngnet
from ..core.schema import SEED_MAX
from ..envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from ..io.runfiles import atomic_write

# state dimensions an EM set may cover (benchmarks/bf_dimension_study.py compares them)
EM_DIMS = {"joints": JOINT_DIMS, "pose": tuple(range(10)), "full": tuple(range(OBS_DIM))}
DATA_DIR = ngnet.DATA_DIR  # wfjax/data


def stats(net: ngnet.NGnet) -> dict:
    cp = np.eye(OBS_DIM)[list(JOINT_DIMS)]
    dn = ngnet.nearest_distances(net, cp, "l2", "none")
    c = np.asarray(net.mu)[:, list(JOINT_DIMS)]
    return {"units": net.size, "nearest_distance_min": float(dn.min()), "nearest_distance_median": float(np.median(dn)),
            "nearest_distance_max": float(dn.max()), "centre_low": c.min(0).round(4).tolist(),
            "centre_high": c.max(0).round(4).tolist()}


def check_args(a) -> None:
    """One-line ValueError for arguments that cannot make a basis set."""
    low = 2 if a.kind in ("grid", "bubble") else 1
    if a.units < low:
        raise ValueError(f"--units must be >= {low} for {a.kind}, got {a.units}")
    for k in ("robots", "steps", "iters"):
        if getattr(a, k) < 1:
            raise ValueError(f"--{k} must be >= 1, got {getattr(a, k)}")
    if not 0 <= a.seed <= SEED_MAX:  # numpy's and JAX's seeds (em uses PRNGKey: 32 bits)
        raise ValueError(f"--seed must be 0 to {SEED_MAX}, got {a.seed}")


def main(a, argv) -> int:
    """Generate and write the set; bad arguments and unwritable outputs are one line (exit 2)."""
    try:
        return generate(a, argv)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def generate(a, argv) -> int:
    check_args(a)
    dims = JOINT_DIMS if a.kind in ("grid", "bubble") else EM_DIMS[a.dims]
    suffix = "" if dims == JOINT_DIMS else f"_{a.dims}"
    out = Path(a.out) if a.out else DATA_DIR / f"humanoid_{a.kind}{a.units}{suffix}.dat"
    t0 = time.time()
    record = {"command": "python scripts/make_basis.py " + " ".join(argv[1:]), "kind": a.kind, "seed": a.seed,
              "dims": list(dims), "joint_box": [list(JOINT_LOW), list(JOINT_HIGH)]}
    if a.kind == "grid":
        net = basis.space_filling(a.units, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM)
    elif a.kind == "bubble":
        net = basis.bubbles(a.units, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, seed=a.seed)
    else:
        from ..envs.humanoid import Humanoid

        env = Humanoid(task=a.task)
        key = jax.random.PRNGKey(a.seed)
        k_collect, k_em = jax.random.split(key)
        data = basis.collect_states(env, k_collect, a.robots, a.steps, low=JOINT_LOW, high=JOINT_HIGH)
        net, log = basis.fit_em(data, a.units, k_em, dims, OBS_DIM, iters=a.iters)
        record.update(task=a.task, robots=a.robots, control_steps=a.steps, states=int(data.shape[0]),
                      em_iterations=a.iters, log_likelihood_first_last=[log["log_likelihood"][0], log["log_likelihood"][-1]],
                      smallest_weight=float(min(log["weights"])))
    out.parent.mkdir(parents=True, exist_ok=True)
    ngnet.save_dat(net, out)
    record.update(stats(net), seconds=round(time.time() - t0, 1), file=out.name)
    atomic_write(out.with_suffix(".json"), json.dumps(record, indent=1))
    print(json.dumps(record, indent=1))
    return 0
