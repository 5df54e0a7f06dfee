"""PD gains of the MuJoCo tasks (issue 38, item 4): how well the PD law of
:mod:`wfjax.envs.mujoco_task` follows DCOB's trajectories, at which cost, for a range of gains.

For each gain scale k (K_p = k × the robot's default, K_d = k × its default), ``--robots`` robots
run ``--steps`` control steps of random DCOB actions — target q_trg a centre of the task's
basis-function set, interval factor from the task's DCOB intervals, the cubic of eqs. (9)-(10) with
T_f = g·max|Δq| (eq. 12) followed to its end — restarting an episode when it ends. Recorded per
scale: the mean |q − q^d| over the driven joints and steps (how far the joints lag the
trajectory), the mean |q − q_trg| at the end of each action (whether an action reaches its
target), the fraction of motor commands at their limit, the mean control cost per step, and the
mean length of the episodes that ended (random actions topple the hopper and the walker).

    PYTHONPATH=. python -m benchmarks.gym_pd_study --task hopper --out results/gym_pd/hopper.json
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

from wfjax.cli.config import make_basis
from wfjax.cli.train import compose
from wfjax.core import trajectory
from wfjax.envs import build_env
from wfjax.io.runfiles import atomic_write


def study(task: str, scales, robots: int, steps: int, seed: int, intervals=None) -> dict:
    env = build_env(task, physics="mujoco")
    cfg = compose([f"task={task}", "method=dcob"])
    net, bf_info = make_basis(cfg["task"], None, env=env)
    dims = list(env.joint_box()[2])
    centres = jnp.asarray(np.asarray(net.mu)[:, dims], jnp.float32)
    g_set = jnp.asarray(intervals or cfg["task"]["per_method"]["dcob"]["intervals"], jnp.float32)
    dt = env.control_dt

    def new_action(s, k):
        k1, k2 = jax.random.split(k)
        q0 = env.cp(env.observe(s))
        qf = centres[jax.random.randint(k1, (), 0, centres.shape[0])]
        T = jnp.maximum(g_set[jax.random.randint(k2, (), 0, g_set.shape[0])] * trajectory.interval_unit(qf, q0), dt)
        return q0, qf, T, jnp.int32(0)

    def one(scale, key):
        kp, kd = scale * env.kp, scale * env.kd

        def f(carry, k):
            s, (q0, qf, T, j) = carry
            k_reset, k_act = jax.random.split(k)
            t = (j + 1).astype(jnp.float32) * dt
            q_des = trajectory.cubic(q0, qf, jnp.zeros_like(qf), jnp.zeros_like(qf), T, t)
            u = env.pd_ctrl(s, q_des, kp, kd)
            s, terms, done, x = env.step_ctrl(s, u)
            q = env.cp(x)
            ended = t >= T
            sat = jnp.mean((jnp.abs(u[env._act]) >= jnp.abs(env._uhi) - 1e-6).astype(jnp.float32))
            rec = (jnp.mean(jnp.abs(q - q_des)), jnp.where(ended, jnp.mean(jnp.abs(q - qf)), jnp.nan), sat,
                   -terms["reward_ctrl"], jnp.where(done, s.steps, 0))
            fresh = env.reset(k_reset)
            s = jax.tree.map(lambda a, b: jnp.where(done, a, b), fresh, s)
            act = jax.tree.map(lambda a, b: jnp.where(ended | done, a, b), new_action(s, k_act), (q0, qf, T, j + 1))
            return (s, act), rec

        k0, k1, ks = jax.random.split(key, 3)
        s = env.reset(k0)
        return jax.lax.scan(f, (s, new_action(s, k1)), jax.random.split(ks, steps))[1]

    keys = jax.random.split(jax.random.PRNGKey(seed), robots)
    run = jax.jit(jax.vmap(jax.vmap(one, (None, 0)), (0, None)))
    t0 = time.time()
    lag, miss, sat, cost, ends = (np.asarray(a) for a in run(jnp.asarray(scales, jnp.float32), keys))
    rows = []
    for i, k in enumerate(scales):
        lens = ends[i][ends[i] > 0]
        rows.append({"scale": k, "kp": k * env.kp, "kd": k * env.kd, "lag_rad": float(lag[i].mean()),
                     "target_miss_rad": float(np.nanmean(miss[i])), "saturated_fraction": float(sat[i].mean()),
                     "ctrl_cost_per_step": float(cost[i].mean()), "episodes_ended": int(lens.size),
                     "mean_episode_steps": float(lens.mean()) if lens.size else None})
    return {"task": task, "robots": robots, "control_steps": steps, "seed": seed, "control_dt": dt,
            "bf": bf_info, "intervals": np.asarray(g_set).tolist(), "seconds": round(time.time() - t0, 1), "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="hopper", choices=["hopper", "walker2d", "halfcheetah"])
    ap.add_argument("--scales", default="0.25,0.5,1,2,4", help="gain scales, comma-separated")
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--intervals", default=None, help="DCOB interval factors [s/rad], comma-separated (default: the task's)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    intervals = [float(g) for g in a.intervals.split(",")] if a.intervals else None
    res = study(a.task, [float(s) for s in a.scales.split(",")], a.robots, a.steps, a.seed, intervals)
    res["command"] = "PYTHONPATH=. python -m benchmarks.gym_pd_study " + " ".join(sys.argv[1:] if argv is None else argv)
    text = json.dumps(res, indent=1)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write(Path(a.out), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
