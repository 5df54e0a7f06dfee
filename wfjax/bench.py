"""Benchmarks (not tests): compile time, wall time and env steps/s of full training runs."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from .cli import compose
from .run import Run, atomic_write, machine

NAV_METHODS = {"dcob": ["method=dcob"], "wfdcob": ["method=wfdcob"], "wf10": ["method=wf", "method.wires=10"],
               "wf20": ["method=wf", "method.wires=20"], "wf40": ["method=wf", "method.wires=40"]}


def bench_runs(cases: dict[str, list[str]], extra: list[str], out: Path | None) -> dict:
    """Train every case once (from a fresh process state per case is not needed: each run compiles
    its own chunk) and collect timings."""
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in cases.items():
            cfg = compose(overrides + extra + [f"out={tmp}", f"name={name}", "progress=false"])
            t0 = time.perf_counter()
            run = Run(cfg, Path(tmp) / name)
            s = run.train(progress=False)
            rows[name] = {k: s[k] for k in ("compile_s", "train_wall_s", "total_wall_s", "env_steps",
                                            "env_steps_per_s", "final_mean_return")}
            rows[name]["end_to_end_s"] = round(time.perf_counter() - t0, 3)
            rows[name]["learners"], rows[name]["episodes"] = s["learners"], s["episodes"]
            print(f"{name:8s} compile {s['compile_s']:6.2f} s  train {s['train_wall_s']:7.2f} s  "
                  f"total {s['total_wall_s']:7.2f} s  {s['env_steps_per_s']:10.4g} env steps/s  "
                  f"return {s['final_mean_return']:.4f}", flush=True)
    result = {"machine": machine(), "overrides": extra, "cases": cases, "results": rows,
              "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, json.dumps(result, indent=1))
    return result


def raw_env_rate(env, batch: int, control_steps: int, repeats: int = 2) -> dict:
    """Control steps/s of the bare env under jit(vmap(scan)) with a hold-position command (every
    learner commands its current C_p(x)): the physics cost the trainer is compared with (in the same
    CPU micro-batches as the trainer's ``loop.microbatch=auto``)."""
    import jax

    def roll(state):
        def step(s, _):
            s, r, d, x = env.step(s, env.cp(env.observe(s)))
            return s, r
        return jax.lax.scan(step, state, None, length=control_steps)

    from .batching import auto_cap, microbatched

    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), batch))
    fn = jax.jit(microbatched(jax.vmap(roll), auto_cap(env)))  # as the trainer's loop.microbatch=auto
    t0 = time.perf_counter()
    states, _ = fn(states)
    jax.block_until_ready(states)
    compile_s = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        states, r = fn(states)
        jax.block_until_ready(r)
        best = min(best, time.perf_counter() - t0)
    rate = batch * control_steps / best
    return {"control_steps_per_s": round(rate, 1), "compile_and_first_s": round(compile_s, 2), "seconds": round(best, 4)}


def trainer_rate(overrides: list[str], batch: int, iterations: int, repeats: int = 2) -> dict:
    """Learner control steps/s of the compiled training chunk at ``batch`` learners (1000 episodes
    each, far more than the measured chunks can finish, with small per-episode log buffers)."""
    import jax
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        cfg = compose(overrides + [f"seeds={batch}", "episodes=1000", f"chunk={iterations}",
                                   f"out={tmp}", "name=b", "progress=false"])
        run = Run(cfg, Path(tmp) / "b")
        carry = run.init()
        compiled, compile_s = run.compile(carry)
        carry = compiled(carry)
        jax.block_until_ready(carry)
        best, steps = float("inf"), 0
        for _ in range(repeats):
            s0 = int(np.asarray(carry[0].env_steps).sum())
            t0 = time.perf_counter()
            carry = compiled(carry)
            jax.block_until_ready(carry)
            dt = time.perf_counter() - t0
            if dt < best:
                best, steps = dt, int(np.asarray(carry[0].env_steps).sum()) - s0
    return {"control_steps_per_s": round(steps / best, 1), "compile_s": round(compile_s, 2),
            "seconds": round(best, 4), "env": run.env}


def bench_throughput(task: str, methods: list[str], batches: list[int], iterations: int, out: Path | None,
                     overrides: list[str] = ()) -> dict:
    """Trainer vs raw env throughput per batch size; physics steps/s where the env has substeps.
    ``overrides`` (key=value) apply to every trainer."""
    rows = []
    for b in batches:
        for m in methods:
            ov = [f"task={task}"] + NAV_METHODS.get(m, [f"method={m}"]) + list(overrides)
            t = trainer_rate(ov, b, iterations)
            env = t.pop("env")
            raw = raw_env_rate(env, b, iterations if task != "nav" else iterations * 10)
            n_sub = int(getattr(env, "n_sub", 1))
            row = {"task": task, "method": m, "batch": b, "n_substeps": n_sub,
                   "trainer_control_steps_per_s": t["control_steps_per_s"],
                   "raw_env_control_steps_per_s": raw["control_steps_per_s"],
                   "trainer_physics_steps_per_s": round(t["control_steps_per_s"] * n_sub, 1),
                   "raw_physics_steps_per_s": round(raw["control_steps_per_s"] * n_sub, 1),
                   "overhead_vs_raw": round(raw["control_steps_per_s"] / t["control_steps_per_s"] - 1, 4),
                   "trainer_compile_s": t["compile_s"]}
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = {"machine": machine(), "iterations": iterations, "overrides": list(overrides), "rows": rows,
              "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, json.dumps(result, indent=1))
    return result
