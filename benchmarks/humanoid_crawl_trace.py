"""Trace near-random humanoid episodes (issue 13, crawl fidelity): uniformly random DCOB actions (the
τ → ∞ limit of the fidelity study's τ0 = 5 policy), one learner, per control step: torso height,
pitch, forward velocity, reward, filtered contacts, the fall penalties and the action boundaries.

    python -m benchmarks.humanoid_crawl_trace --episodes 20 [override ...]

Prints one summary line per episode and an aggregate (time to the first torso/head contact, penalties
per episode, return split into forward / sideward / fall parts, the links touching when the first
penalty comes); ``--out FILE.npz`` keeps the per-step arrays.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    p.add_argument("--state-abbrev", action="store_true",
                   help="abbreviation distance ||mu_k - x|| in the full state (reference MDCOB1 quirk)")
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)

    import jax
    import jax.numpy as jnp

    from wfjax.cli.train import compose
    from wfjax.cli.config import build
    from wfjax.envs import humanoid_model as hm

    cfg = compose(["task=crawl", "method=dcob", *a.overrides])
    built = build(cfg)
    env, aset = built.env, built.aset
    theta = aset.init_params(jax.random.PRNGKey(0))
    from wfjax.core import trajectory

    def _begin(s, x, i):
        phi = aset.features(x)
        exe = aset.begin(theta, i, env.cp(x), phi, x)
        if a.state_abbrev:
            mu = jnp.asarray(aset.net.mu, jnp.float32)[i // len(aset.intervals)]
            T_n = trajectory.abbreviated(exe.T, trajectory.feature_weighted_dn(phi, jnp.asarray(aset.dn)),
                                         jnp.sqrt(jnp.sum((mu - x) ** 2)))
            exe = exe.replace(n=trajectory.num_steps(T_n, aset.dt, aset.max_action_steps))
        return exe

    begin = jax.jit(_begin)
    start = jax.jit(env.start_action)
    obs = jax.jit(env.observe)

    @jax.jit
    def step(s, x, exe):
        q_des = aset.command(exe, env.cp(x))
        s, r, d, x1 = env.step(s, q_des)
        return s, r, d, x1, exe.replace(j=exe.j + 1)

    rng = np.random.default_rng(a.seed)
    rows = []
    for ep in range(a.episodes):
        s = env.reset(jax.random.PRNGKey(ep))
        x = obs(s)
        done, t, ret, n_act, pens, first_pen, fwd = False, 0, 0.0, 0, [], None, 0.0
        trace = []
        while not done:
            i = jnp.int32(rng.integers(aset.n_choices))
            exe = begin(s, x, i)
            s = start(s)
            n_act += 1
            armed_before = True
            for _ in range(int(exe.n)):
                s, r, d, x, exe = step(s, x, exe)
                t += 1
                r = float(r)
                ret += r
                qp = np.asarray(env.qpos(s))
                qv = np.asarray(env.qvel(s))
                pen = armed_before and not bool(s.task["fall_armed"])
                armed_before = bool(s.task["fall_armed"])
                if pen:
                    pens.append(t)
                    if first_pen is None:
                        first_pen = (t, np.flatnonzero(np.asarray(s.contact)).tolist(), qp[2])
                w, qx, qy, qz = qp[3:7]
                pitch = np.degrees(np.arcsin(np.clip(2 * (w * qy - qz * qx), -1, 1)))
                trace.append((t, n_act, qp[0], qp[2], pitch, qv[0], r, int(pen),
                              int(np.asarray(s.contact).astype(int) @ (1 << np.arange(hm.N_LINKS)))))
                fwd += 50 * qv[0] * env.control_dt
                if bool(d):
                    done = True
                    break
        tr = np.asarray(trace)
        rows.append((ep, t, ret, n_act, len(pens), first_pen, tr[-1, 2]))
        print(f"ep {ep:2d}: len {t:4d} steps ({t*env.control_dt:.2f} s) return {ret:7.2f} actions {n_act:3d} "
              f"penalties {len(pens):2d} first at step {first_pen[0] if first_pen else None} "
              f"links {first_pen[1] if first_pen else None} x_end {tr[-1,2]:+.3f} m  min z {tr[:,3].min():.3f} "
              f"fwd≈{fwd:+.2f}", flush=True)
        if a.out:
            np.savez(f"{a.out}_ep{ep}.npz", trace=tr)
    lens = np.array([r[1] for r in rows])
    rets = np.array([r[2] for r in rows])
    fp = np.array([r[5][0] for r in rows if r[5]])
    print(f"mean return {rets.mean():.2f}, positive {np.mean(rets > 0):.0%}, best {rets.max():.2f}, "
          f"mean length {lens.mean():.0f} steps, first penalty at {fp.mean() if fp.size else float('nan'):.0f} steps "
          f"(median {np.median(fp) if fp.size else float('nan'):.0f}), mean actions {np.mean([r[3] for r in rows]):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
