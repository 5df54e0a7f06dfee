"""Throughput of the humanoid env: physics steps/s under jit(vmap(step)) beside C MuJoCo (issue 3).

MJX: ``jax.jit(jax.vmap(env.step))`` over a batch of learners (on the CPU in consecutive micro-batches
of 32, see wfjax.core.batching), each call = one 5 ms control step = ``n_sub`` physics steps per learner; the command is a fixed crawling-like pose so that contacts are
active. C MuJoCo: ``mujoco.rollout`` of the same model (1 and 2 threads, one trajectory per thread
chunk), controls held like the env's. Reports physics steps per second (and control steps/s).

    python -m benchmarks.humanoid_env --batches 1,25,256,1024 --duration 5 \
        --out results/bench/humanoid_env_cpu.json
    # GPU (device tool):  --batches 25,1024,4096,16384,65536
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import mujoco.rollout  # noqa: F401  (submodule)
import numpy as np

from wfjax.core.batching import auto_cap, chunk_size, microbatched
from wfjax.envs import humanoid_model as hm
from wfjax.envs.humanoid import Humanoid

COMMAND = np.array([1.4, 0.4, 0.8, -1.2, 0.3], np.float32)  # lean-forward crawling pose


def bench_mjx(env: Humanoid, batch: int, duration: float, microbatch: int) -> dict:
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    states = jax.jit(jax.vmap(env.reset))(keys)
    cmd = jnp.broadcast_to(jnp.asarray(COMMAND), (batch, hm.Q_DIM))
    step = jax.jit(microbatched(jax.vmap(env.step), microbatch))
    t0 = time.perf_counter()
    states, r, done, x = step(states, cmd)
    jax.block_until_ready(x)
    compile_s = time.perf_counter() - t0
    for _ in range(3):  # warm-up
        states, r, done, x = step(states, cmd)
    jax.block_until_ready(x)
    n = 0
    t0 = time.perf_counter()
    while True:
        states, r, done, x = step(states, cmd)
        n += 1
        if n % 5 == 0:
            jax.block_until_ready(x)
            if time.perf_counter() - t0 >= duration:
                break
    jax.block_until_ready(x)
    el = time.perf_counter() - t0
    return {
        "batch": batch,
        "microbatch": chunk_size(batch, microbatch),
        "compile_s": compile_s,
        "control_calls": n,
        "seconds": el,
        "physics_steps_per_s": batch * n * env.n_sub / el,
        "control_steps_per_s": batch * n / el,
        "compiled_once": step._cache_size() == 1,
        "invalid": int(np.asarray(states.invalid).sum()),
    }


def bench_c(env: Humanoid, nthread: int, duration: float) -> dict:
    m = env.mj_model
    d = mujoco.MjData(m)
    ctrl = hm.coupling_matrix() @ COMMAND
    nstep = int(round(2.0 / env.dt))  # 2 s trajectories
    ntraj = max(nthread, 2)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.tile(state0, (ntraj, 1))
    control = np.tile(ctrl, (ntraj, nstep, 1))
    with mujoco.rollout.Rollout(nthread=nthread) as ro:
        ro.rollout([m] * ntraj, datas, init, control)  # warm-up
        n = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < duration:
            ro.rollout([m] * ntraj, datas, init, control)
            n += 1
        el = time.perf_counter() - t0
    return {"threads": nthread, "physics_steps_per_s": n * ntraj * nstep / el, "seconds": el}


def machine() -> dict:
    info = {
        "platform": platform.platform(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "jax_backend": jax.default_backend(),
        "devices": [str(dv) for dv in jax.devices()],
    }
    try:
        info["device_kind"] = jax.devices()[0].device_kind
    except Exception:  # noqa: BLE001
        pass
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        info["loadavg_at_start"] = os.getloadavg()
    except OSError:
        pass
    return info


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batches", default="1,25,256,1024")
    p.add_argument("--duration", type=float, default=5.0, help="timed seconds per configuration")
    p.add_argument("--task", default="crawl")
    p.add_argument("--physics-dt", type=float, default=0.001)
    p.add_argument("--c-threads", default="1,2", help="C MuJoCo thread counts ('' to skip)")
    p.add_argument("--microbatch", default="auto",
                   help="learners stepped at once (lax.map over chunks); auto: 32 on the CPU (XLA deadlocks "
                        "above ~48 there), off elsewhere; 0: off")
    p.add_argument("--out", default="results/bench/humanoid_env_cpu.json")
    args = p.parse_args(argv)
    env = Humanoid(task=args.task, physics_dt=args.physics_dt, physics="mjx")  # the MJX env vs C MuJoCo
    mb = auto_cap(env) if args.microbatch == "auto" else int(args.microbatch)
    res = {
        "command": "python " + " ".join([sys.argv[0]] + (argv if argv is not None else sys.argv[1:])),
        "machine": machine(),
        "env": repr(env),
        "model": {
            "ncontact_slots": int(env._state0.phys._impl.contact.dist.shape[0]),
            "nefc": int(env._state0.phys._impl.efc_J.shape[0]),
            "solver": "Newton",
            "iterations": env.config.iterations,
            "ls_iterations": env.config.ls_iterations,
            "armature": env.config.armature,
        },
        "mjx": [],
        "c_mujoco": [],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for t in [int(x) for x in args.c_threads.split(",") if x]:
        r = bench_c(env, t, args.duration)
        print("C MuJoCo", json.dumps(r), flush=True)
        res["c_mujoco"].append(r)
    out.write_text(json.dumps(res, indent=1))
    for b in [int(x) for x in args.batches.split(",") if x]:
        r = bench_mjx(env, b, args.duration, mb)
        print("MJX", json.dumps(r), flush=True)
        res["mjx"].append(r)
        out.write_text(json.dumps(res, indent=1))  # partial results survive an interrupted run
    print("wrote", out)


if __name__ == "__main__":
    main()
