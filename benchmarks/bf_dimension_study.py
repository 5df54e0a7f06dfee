"""Which state dimensions should the humanoid's basis functions cover (issue 4, §VI-A)?

The paper generates the NGnet before learning "so that it can estimate the robot's dynamics". This
study measures exactly that for candidate sets of the same size: how well a linear model on the
features, Δx ≈ Wᵀ[φ(x_t); 1], predicts the state change over ``--horizon`` control steps
(20 ms = about one DCOB action at the start of learning) on held-out random DCOB-style motions
(`wfjax.core.basis.random_motions`), as R² per state dimension (ridge regression, float64).

The ridge strength is chosen per set on a validation split of the fitting robots. The action-set
side is reported too: DCOB's actions target C_p(μ_k), so units that differ only outside the joint
angles give near-duplicate actions; ``dn_median`` is the median nearest-neighbour distance of the
units' C_p projections (eq. 14, no floor) and ``crowded`` the fraction of units closer than 0.1 rad.

Candidates (each fitted by EM on the states of the *training* robots, same seed and size):
  joints5  — units on the five joint angles C_p (the reference's subspace; the project default)
  pose10   — torso height and orientation plus the joint angles (the reference's 6/7-DoF sets add
             the torso's pitch to the joint angles)
  joints10 — units on the joint angles and joint rates (C_p, C_d)
  full21   — units on the full 21-D state
  grid300  — the committed deterministic 300-unit space-filling set (joint angles)

    python -m benchmarks.bf_dimension_study --out results/bf_dimension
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

from wfjax.core import basis, ngnet
from wfjax.cli.make_basis import DATA_DIR
from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from wfjax.envs.humanoid import Humanoid
from wfjax.train.batch import machine
from wfjax.io.runfiles import atomic_write

GROUPS = {"torso height": [0], "torso quaternion": [1, 2, 3, 4], "joint angles": list(range(5, 10)),
          "torso velocities": list(range(10, 16)), "joint rates": list(range(16, 21))}
CANDIDATES = {"joints5": list(JOINT_DIMS), "pose10": list(range(10)),
              "joints10": list(JOINT_DIMS) + list(range(16, 21)), "full21": list(range(OBS_DIM))}
RIDGES = (1e-6, 1e-4, 1e-2, 1.0)


def feats(net, x):
    return np.asarray(jax.jit(jax.vmap(lambda v: ngnet.features(net, v)))(jnp.asarray(x, jnp.float32)), np.float64)


def design(net, x):
    return np.hstack([feats(net, x), np.ones((len(x), 1))])


def ridge_fit(A, y, ridge):
    return np.linalg.solve(A.T @ A + ridge * np.eye(A.shape[1]), A.T @ y)


def r2(y, pred) -> np.ndarray:
    var = y.var(0)
    return 1.0 - ((y - pred) ** 2).mean(0) / np.where(var > 0, var, 1.0)


def evaluate(net, x0_tr, d_tr, x0_te, d_te, n_val: int) -> tuple[np.ndarray, float]:
    """Held-out R² per state dimension of Δx ~ [φ(x); 1], the ridge chosen on the last ``n_val``
    fitting transitions (mean R²), then refitted on all of them."""
    A, B = design(net, x0_tr), design(net, x0_te)
    fit, val = slice(0, len(A) - n_val), slice(len(A) - n_val, len(A))
    best = max(RIDGES, key=lambda lam: r2(d_tr[val], A[val] @ ridge_fit(A[fit], d_tr[fit], lam)).mean())
    return r2(d_te, B @ ridge_fit(A, d_tr, best)), best


def action_side(net) -> dict:
    c = np.asarray(net.mu, np.float64)[:, list(JOINT_DIMS)]
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.diag(np.full(len(c), np.inf))
    nn = d.min(1)
    return {"dn_median": float(np.median(nn)), "crowded": float((nn < 0.1).mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="jump")
    ap.add_argument("--units", type=int, default=202)
    ap.add_argument("--robots", type=int, default=16, help="robots for fitting (the same number is held out)")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--horizon", type=int, default=4)
    ap.add_argument("--em-iters", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results/bf_dimension"))
    a = ap.parse_args()
    t0 = time.time()
    env = Humanoid(task=a.task)
    k_tr, k_te, k_em = jax.random.split(jax.random.PRNGKey(a.seed), 3)
    box = dict(low=JOINT_LOW, high=JOINT_HIGH)
    xs_tr, dn_tr = basis.random_motions(env, k_tr, a.robots, a.steps, **box)
    xs_te, dn_te = basis.random_motions(env, k_te, a.robots, a.steps, **box)
    x0_tr, x1_tr = basis.transitions(xs_tr, dn_tr, a.horizon)
    x0_te, x1_te = basis.transitions(xs_te, dn_te, a.horizon)
    em_states = xs_tr[:, ::4].reshape(-1, OBS_DIM)
    em_states = em_states[np.all(np.isfinite(em_states), axis=1)]
    nets = {name: basis.fit_em(em_states, a.units, k_em, dims, OBS_DIM, iters=a.em_iters)[0]
            for name, dims in CANDIDATES.items()}
    nets["grid300"] = ngnet.load_dat(DATA_DIR / "humanoid_grid300.dat")
    rows = {}
    n_val = len(x0_tr) // 4  # the last robots' transitions (rows are robot-major)
    for name, net in nets.items():
        r, lam = evaluate(net, x0_tr, x1_tr - x0_tr, x0_te, x1_te - x0_te, n_val)
        rows[name] = {"units": net.size, "ridge": lam, "r2_mean": float(r.mean()),
                      "r2_groups": {g: float(r[i].mean()) for g, i in GROUPS.items()}, "r2_per_dim": r.tolist(),
                      **action_side(net)}
        print(f"{name:9s} units {net.size:4d} ridge {lam:g} mean R² {r.mean():.3f}  "
              + "  ".join(f"{g} {r[i].mean():.3f}" for g, i in GROUPS.items()), flush=True)
    res = {"command": "python " + " ".join(sys.argv), "args": {k: str(v) for k, v in vars(a).items()},
           "machine": machine(), "transitions": {"fit": int(len(x0_tr)), "held_out": int(len(x0_te))},
           "em_states": int(len(em_states)), "candidates": {k: v for k, v in CANDIDATES.items()},
           "results": rows, "seconds": round(time.time() - t0, 1)}
    a.out.mkdir(parents=True, exist_ok=True)
    atomic_write(a.out / "study.json", json.dumps(res, indent=1))
    lines = ["| BF set | units | mean R² | " + " | ".join(GROUPS) + " | C_p NN distance (median) | crowded |",
             "|---|---|---|" + "---|" * len(GROUPS) + "---|---|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['units']} | {r['r2_mean']:.3f} | "
                     + " | ".join(f"{r['r2_groups'][g]:.3f}" for g in GROUPS)
                     + f" | {r['dn_median']:.3f} | {r['crowded']:.2f} |")
    atomic_write(a.out / "study.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
