"""Training benchmarks (not tests): compile time, wall time and env steps/s of full training runs,
and the trainer's control steps/s next to the bare env's.

    python -m benchmarks.bench nav [--out results/bench/nav_cpu.json] [key=value ...]
        25 seeds x 1000 episodes for DCOB, WF-DCOB and WF-10/20/40 on the maze (compile, wall,
        env steps/s); extra key=value overrides apply to every case.
    python -m benchmarks.bench throughput --task crawl --methods dcob,wfdcob --batches 1,25,256 \\
        [--iterations 200] [--physics mjx,mujoco] [--out results/bench/crawl_cpu.json] [key=value ...]
        trainer control steps/s next to the bare env's at each batch size (one chunk, compiled once):
        the env replaying the trainer's own window (--baselines replay: overhead_vs_replay), holding
        a standing pose (hold) or doing random motions (random); key=value overrides apply to every trainer.

``python scripts/bench.py ...`` is the same from any directory of a checkout.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

from wfjax.cli.train import compose
from wfjax.train.devices import configure_from_argv
from wfjax.envs import TASKS, env_class
from wfjax.cli.config import build
from wfjax.cli.run import Run
from wfjax.train.batch import Batch, machine
from wfjax.io.runfiles import atomic_write

NAV_METHODS = {"dcob": ["method=dcob"], "wfdcob": ["method=wfdcob"], "wf10": ["method=wf", "method.wires=10"],
               "wf20": ["method=wf", "method.wires=20"], "wf40": ["method=wf", "method.wires=40"]}


def command_line() -> str:
    """The command that made a result (stored next to its numbers): ``python -m benchmarks.<name> ...``
    for a module run with ``-m``, else ``python <script> ...``."""
    spec = getattr(sys.modules["__main__"], "__spec__", None)
    head = ["-m", spec.name] if spec is not None and spec.name else sys.argv[:1]
    return "python " + shlex.join(head + sys.argv[1:])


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
    result = {"command": command_line(), "machine": machine(), "overrides": extra, "cases": cases,
              "results": rows, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, json.dumps(result, indent=1))
    return result


def best_seconds(fn, args, repeats: int) -> float:
    """The shortest of ``repeats`` timed calls ``fn(*args)`` (compiled already; inputs reused)."""
    import jax

    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def raw_env_rate(env, batch: int, control_steps: int, repeats: int = 2, motion: str = "hold") -> dict:
    """Control steps/s of the bare env under jit(vmap(scan)), in the same CPU micro-batches as the
    trainer's ``loop.microbatch=auto``. ``motion``: "hold" (every learner commands its current
    C_p(x): a standing robot) or "random" (random DCOB-style motions over the joint box with
    resets, :func:`wfjax.core.basis.motion_policy`: a robot that moves and falls like an exploring
    learner; MJX's solver work, and so its cost, depends on the motion)."""
    import jax

    from wfjax.core.basis import motion_policy
    from wfjax.core.batching import auto_cap, microbatched

    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    states = jax.vmap(env.reset)(keys)
    if motion == "hold":
        def roll(state):
            def step(s, _):
                s, r, d, x = env.step(s, env.cp(env.observe(s)))
                return s, r
            return jax.lax.scan(step, state, None, length=control_steps)
    elif motion == "random":
        from wfjax.envs import humanoid_model as hm

        box = {"low": hm.JOINT_LOW, "high": hm.JOINT_HIGH} if env.q_dim == len(hm.JOINT_LOW) else {}
        start, mstep = motion_policy(env, **box)
        states = (states, jax.vmap(start)(states, keys), jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys))

        def roll(carry):
            state, m, key = carry
            key, k = jax.random.split(key)
            (state, m), (x, d) = jax.lax.scan(mstep, (state, m), jax.random.split(k, control_steps))
            return (state, m, key), d
    else:
        raise ValueError(f"motion must be 'hold' or 'random', got {motion!r}")
    fn = jax.jit(microbatched(jax.vmap(roll), auto_cap(env)))
    t0 = time.perf_counter()
    states, _ = jax.block_until_ready(fn(states))
    compile_s = time.perf_counter() - t0
    best = best_seconds(fn, (states,), repeats)
    rate = batch * control_steps / best
    return {"control_steps_per_s": round(rate, 1), "compile_and_first_s": round(compile_s, 2), "seconds": round(best, 4),
            "motion": motion}


def record_window(trainer, carry, iterations: int):
    """The env-side trace of the next ``iterations`` scan iterations of ``trainer`` from ``carry``
    (per-step schedule; ``carry`` is not consumed): per learner and control step the commanded
    q^d, whether the learner's env stepped, and whether a new episode began (its env was reset).
    Arrays are (B, iterations, ...)."""
    import jax
    import jax.numpy as jnp

    from wfjax.core.batching import microbatched
    from wfjax.train.state import Carry

    env = trainer.env

    def fn(batch, rec):
        def body(c, _):
            b = c[0]
            q = jax.vmap(lambda e, x: trainer.aset.command(e, env.cp(x)))(b.action.exe, b.x)
            moved = jax.vmap(trainer.active)(b) & ~b.action.waiting
            c = trainer.iteration(c)
            return c, (q, moved, c[0].episode != b.episode)
        ys = jax.lax.scan(body, Carry(batch, rec), None, length=iterations)[1]
        return jax.tree.map(lambda y: jnp.swapaxes(y, 0, 1), ys)

    return jax.jit(microbatched(fn, trainer.loop.microbatch))(*carry)


def replay(env, env_state, window):
    """The bare env replaying a recorded window (:func:`record_window`) from ``env_state`` (one
    learner; vmap it): the same commands, stand-stills and resets, hence the same physical states
    and MJX solver work as the trainer's window, without any learning. Assumes a deterministic
    reset (the humanoid's standing start)."""
    import jax
    import jax.numpy as jnp

    fresh = env.start_action(env.reset(jax.random.PRNGKey(0)))

    def step(s, inp):
        q, moved, reset = inp
        s = jax.tree.map(lambda a, b: jnp.where(moved, a, b), env.step(s, q)[0], s)
        return jax.tree.map(lambda a, b: jnp.where(reset, a, b), fresh, s), None

    return jax.lax.scan(step, env_state, window)[0]


def replay_rate(env, env_state, window, microbatch: int, repeats: int = 2) -> dict:
    """Seconds of :func:`replay` over the batch (best of ``repeats`` after a compiling run)."""
    import jax

    from wfjax.core.batching import microbatched

    fn = jax.jit(microbatched(jax.vmap(lambda s, w: replay(env, s, w)), microbatch))
    jax.block_until_ready(fn(env_state, window))
    return {"seconds": round(best_seconds(fn, (env_state, window), repeats), 4),
            "control_steps": int(window[1].sum())}


def replay_c_rate(env, env_state, window, repeats: int = 2) -> dict:
    """Seconds of raw C MuJoCo (``mujoco.batch``, no JAX) replaying a recorded window on the C
    backend's model, as one Batch on every core of the process (at most one thread per simulation,
    as the trainer's Batches): per control step the whole batch
    does the engine's ``n_sub`` substeps with the same records as the callback, learners that stood
    still get their state back, new episodes restart from the standing row. The physics floor of
    ``physics=mujoco`` on this machine, whatever the trainer's ``cpu_devices`` / ``physics_threads``."""
    import numpy as np
    from mujoco import batch as mjbatch

    from wfjax.envs import humanoid_model as hm
    from wfjax.envs import usable_cores

    eng = env.engine
    q, moved, reset = (np.asarray(a) for a in window)
    rows0 = np.asarray(env_state.phys.words).view(np.float64)
    fresh = eng.row(eng.initial())
    coupling = hm.coupling_matrix().astype(np.float64)
    B, T = moved.shape
    threads = min(usable_cores(), B)
    b = mjbatch.Batch(eng.model, nsim=B, nthread=threads)
    ctrl = b.bind("ctrl")
    best = float("inf")
    for _ in range(repeats):
        b.state[:] = rows0
        t0 = time.perf_counter()
        for t in range(T):
            keep = b.state[~moved[:, t]].copy()
            ctrl[:] = q[:, t] @ coupling.T
            b.rollout(eng.n_sub, record=("qpos", "qvel", "sensordata"))
            b.state[~moved[:, t]] = keep
            b.state[reset[:, t]] = fresh
        best = min(best, time.perf_counter() - t0)
    return {"seconds": round(best, 4), "control_steps": int(moved.sum()), "threads": threads}


def trainer_rate(overrides: list[str], batch: int, iterations: int, repeats: int = 2,
                 with_replay: bool = False) -> dict:
    """Learner control steps/s of the compiled training chunk at ``batch`` learners (1000 episodes
    each, far more than the measured chunks can finish, with small per-episode log buffers).

    With ``with_replay``, one more chunk is recorded (:func:`record_window`), timed (best of ``repeats``
    runs from copies of the same carry), and replayed on the bare env (:func:`replay_rate`, best of
    ``repeats``): ``overhead_vs_replay`` compares the time per control step of trainer and physics on
    the same trajectory (identical up to float rounding of the recording)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        cfg = compose(overrides + [f"seeds={batch}", "episodes=1000", f"chunk={iterations}",
                                   f"out={tmp}", "name=b", "progress=false"])
        run = Batch(build(cfg))  # the learners alone: no run folder
        if with_replay and run.trainer.loop.sync_actions:
            raise ValueError("replay needs the per-step schedule (loop.sync_actions=false)")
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
        out = {"control_steps_per_s": round(steps / best, 1), "compile_s": round(compile_s, 2),
               "seconds": round(best, 4), "env": run.env}
        if with_replay:
            window = jax.block_until_ready(record_window(run.trainer, carry, iterations))
            env0 = jax.tree.map(jnp.copy, carry[0].env)
            s0, dt = int(np.asarray(carry[0].env_steps).sum()), float("inf")
            for _ in range(repeats):  # the same window each time, from a copy (the chunk donates it)
                c = jax.block_until_ready(jax.tree.map(jnp.copy, carry))
                t0 = time.perf_counter()
                c = jax.block_until_ready(compiled(c))
                dt = min(dt, time.perf_counter() - t0)
            steps = int(np.asarray(c[0].env_steps).sum()) - s0
            rep = replay_rate(run.env, env0, window, run.trainer.loop.microbatch, repeats)
            if run.env.capabilities.physics_engine and run.env.physics == "mujoco":
                c_rep = replay_c_rate(run.env, env0, window, repeats)
                out |= {"replay_c_seconds": c_rep["seconds"], "raw_c_threads": c_rep["threads"],
                        "trainer_devices": int(run.mesh.devices.size),  # and the threads each device's Batch ran:
                        "trainer_physics_threads": run.env.engine.batch_threads(run.n_padded // run.mesh.devices.size),
                        "overhead_vs_raw_c": round((dt / steps) / (c_rep["seconds"] / c_rep["control_steps"]) - 1, 4)}
            # per control step: the recording (same code, compiled apart) may round differently
            out |= {"window_seconds": round(dt, 4), "window_control_steps": steps, "replay_seconds": rep["seconds"],
                    "replay_control_steps": rep["control_steps"],
                    "overhead_vs_replay": round((dt / steps) / (rep["seconds"] / rep["control_steps"]) - 1, 4)}
    return out


def bench_throughput(task: str, methods: list[str], batches: list[int], iterations: int, out: Path | None,
                     overrides: list[str] = (), baselines: tuple[str, ...] = ("replay", "hold"),
                     physics: tuple[str, ...] = ("auto",), repeats: int = 2) -> dict:
    """Trainer vs raw env throughput per batch size; physics steps/s where the env has substeps.
    ``overrides`` (key=value) apply to every trainer. ``baselines`` (physics envs): "replay" (the
    bare env replaying the trainer's own window: the overhead that counts), "hold" (a standing
    robot), "random" (random DCOB-style motions); the maze is compared with its "hold" rollout.
    ``physics``: the humanoid engines to measure side by side (``physics=`` of each trainer); on the
    C backend ``overhead_vs_raw_c`` compares with raw C MuJoCo replaying the same window. Every
    rate is the best of ``repeats`` timed chunks (a shared machine only ever slows a run down)."""
    unknown = set(baselines) - {"replay", "hold", "random"}
    if unknown:
        raise ValueError(f"unknown baselines {sorted(unknown)}; choose from replay, hold, random")
    has_engine = env_class(task).capabilities.physics_engine  # else one measurement, no physics= override
    rows = []
    for b, engine in [(b, e) for e in (physics if has_engine else ("auto",)) for b in batches]:
        raw = {}  # the env does not depend on the method: one raw measurement per batch and motion
        for m in methods:
            ov = [f"task={task}"] + NAV_METHODS.get(m, [f"method={m}"]) + list(overrides)
            ov += [f"physics={engine}"] if has_engine else []
            t = trainer_rate(ov, b, iterations, repeats, with_replay=has_engine and "replay" in baselines)
            env = t.pop("env")
            n_sub = env.n_sub if has_engine else 1
            steps = iterations if has_engine else iterations * 10
            for motion in [x for x in ("hold", "random") if x in baselines] if has_engine else ["hold"]:
                if motion not in raw:
                    raw[motion] = raw_env_rate(env, b, steps, repeats, motion=motion)["control_steps_per_s"]
            tr = t["control_steps_per_s"]
            row = {"task": task, "method": m, "batch": b, "physics": env.physics if has_engine else None, "n_substeps": n_sub, "trainer_control_steps_per_s": tr,
                   "trainer_physics_steps_per_s": round(tr * n_sub, 1), "trainer_compile_s": t["compile_s"]}
            for motion, rate in raw.items():
                row |= {f"raw_{motion}_control_steps_per_s": rate, f"raw_{motion}_physics_steps_per_s": rate * n_sub,
                        f"overhead_vs_{motion}": round(rate / tr - 1, 4)}
            row |= {k: t[k] for k in ("overhead_vs_replay", "window_seconds", "window_control_steps",
                                      "replay_seconds", "replay_control_steps", "replay_c_seconds",
                                      "raw_c_threads", "trainer_devices", "trainer_physics_threads",
                                      "overhead_vs_raw_c") if k in t}
            if "replay_seconds" in t:  # the trainer's steady chunk rate against the replay (adjacent windows)
                row["overhead_vs_replay_chunk_rate"] = round(
                    t["replay_control_steps"] / t["replay_seconds"] / tr - 1, 4)
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = {"command": command_line(), "machine": machine(), "iterations": iterations, "repeats": repeats,
              "overrides": list(overrides), "rows": rows, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, json.dumps(result, indent=1))
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.bench nav|throughput ...`` (see the module docstring). ``cpu_devices=N``
    among the overrides reaches XLA first (importing this module does not start JAX's backends)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    configure_from_argv(argv, default=None)  # one CPU device unless cpu_devices= is given
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite", choices=["nav", "throughput"])
    ap.add_argument("--methods", default=",".join(NAV_METHODS), help="comma list of " + ",".join(NAV_METHODS))
    ap.add_argument("--task", default="nav", choices=list(TASKS))
    ap.add_argument("--batches", default="1,25,256")
    ap.add_argument("--iterations", type=int, default=200, help="scan iterations per timed chunk")
    ap.add_argument("--repeats", type=int, default=2, help="timed chunks per rate (the best counts)")
    ap.add_argument("--baselines", default="replay,hold",
                    help="humanoid raw-env baselines: comma list of replay (the trainer's own window), hold, random")
    ap.add_argument("--physics", default="auto", help="humanoid engines side by side: comma list of auto, mujoco, mjx")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_intermixed_args(argv)
    if a.suite == "throughput":
        bench_throughput(a.task, a.methods.split(","), [int(b) for b in a.batches.split(",")], a.iterations, a.out,
                         a.overrides, tuple(a.baselines.split(",")), tuple(a.physics.split(",")), a.repeats)
        return 0
    unknown = [m for m in a.methods.split(",") if m not in NAV_METHODS]
    if unknown:
        print(f"error: unknown methods {unknown}; choose from {', '.join(NAV_METHODS)}", file=sys.stderr)
        return 1
    bench_runs({m: NAV_METHODS[m] for m in a.methods.split(",")}, a.overrides, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
