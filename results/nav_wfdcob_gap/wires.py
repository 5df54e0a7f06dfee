"""How far the WF-DCOB wires move on the maze, and whether the clip of eq. (17) can bind.

``python results/nav_wfdcob_gap/wires.py [overrides...]`` trains one WF-DCOB run (same overrides as
scripts/train.py, into a temporary folder) and prints, over all learners' wires after training:
the largest change of the interval factor g_i and of the target q_i^trg from their eq. (16) values,
the share of wires whose target moved by more than 1e-3, the share lying on the eq. (13) boundary,
and the largest |∂Q/∂U| at a fresh draw of states/wires (the part of ∇Q that eq. 17 could clip)."""

import sys
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from wfjax.cli import compose
from wfjax.run import Run


def main(argv):
    cfg = compose(["method=wfdcob", "progress=false", "checkpoint.enabled=false", *argv])
    with tempfile.TemporaryDirectory() as tmp:
        run = Run(cfg, Path(tmp) / "run")
        final = {}
        run.train(progress=False, on_chunk=lambda c, n: final.update(carry=c))
    aset = run.aset
    U0 = np.asarray(aset.init_params(jax.random.PRNGKey(0)).U, np.float64)
    params = final["carry"][0].params
    U = np.asarray(params.U, np.float64)[: run.n]  # (learners, W, 1+Q)
    dg = np.abs(U[..., 0] - U0[None, :, 0])
    dq = U[..., 1:] - U0[None, :, 1:]
    pnorm = aset.project_norm or aset.norm
    dist = np.abs(dq).max(-1) if pnorm == "max" else np.sqrt((dq**2).sum(-1))
    radius = aset.Fn * np.asarray(aset.dn, np.float64)[np.repeat(np.arange(aset.net.size), len(aset.interval_ranges))]
    print(f"learners {run.n}, wires {U.shape[1]}")
    print(f"max |g_i - g_i(0)| = {dg.max():.3g}")
    print(f"max ||q_trg - C_p mu|| = {dist.max():.3g} (radius {radius.min():.3g}..{radius.max():.3g})")
    print(f"wires with target moved > 1e-3: {(dist > 1e-3).mean():.4f}; on the eq. 13 boundary: "
          f"{(dist > radius[None] * (1 - 1e-4)).mean():.4f}")
    # |dQ/dU| and ||grad Q|| at every learner's final parameters, random states, every wire
    rng = np.random.default_rng(0)
    xs = jnp.asarray(rng.uniform(-1, 1, size=(64, 2)), jnp.float32)
    one = jax.tree.map(lambda a: a[: run.n], params)

    def norms(p, x):
        phi = aset.features(x)
        q = aset.choice_values(p, phi)
        def per_wire(i):
            _, dq_, gU = aset.value_factors(p, q, i, p.U[i])
            return jnp.sqrt(jnp.sum(dq_**2) * jnp.sum(phi**2) + jnp.sum(gU**2)), jnp.sqrt(jnp.sum(gU**2))
        return jax.vmap(per_wire)(jnp.arange(aset.n_choices))

    g_all, gU = jax.jit(jax.vmap(lambda p: jax.vmap(lambda x: norms(p, x))(xs)))(one)
    print(f"||grad Q|| over learners x 64 states x wires: max {float(g_all.max()):.3g}, "
          f"share > 1: {float((g_all > 1).mean()):.4f}; max ||dQ/dU|| {float(gU.max()):.3g}")


if __name__ == "__main__":
    main(sys.argv[1:])
