#!/usr/bin/env python
"""Training benchmarks.

    python scripts/bench.py nav [--out results/bench/nav_cpu.json] [key=value ...]
        25 seeds x 1000 episodes for DCOB, WF-DCOB and WF-10/20/40 on the maze (compile, wall,
        env steps/s); extra key=value overrides apply to every case.
    python scripts/bench.py throughput --task crawl --methods dcob,wfdcob --batches 1,25,256 \
        [--iterations 200] [--physics mjx,mujoco] [--out results/bench/crawl_cpu.json] [key=value ...]
        trainer control steps/s next to the bare env's at each batch size (one chunk, compiled once):
        the env replaying the trainer's own window (--baselines replay: overhead_vs_replay), holding
        a standing pose (hold) or doing random motions (random); key=value overrides apply to every trainer.
"""
import argparse
import sys
from pathlib import Path

from wfjax.devices import configure_from_argv

configure_from_argv(sys.argv[1:])  # cpu_devices=N (an override) must reach XLA before JAX starts

from wfjax.bench import NAV_METHODS, bench_runs, bench_throughput  # noqa: E402

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite", choices=["nav", "throughput"])
    ap.add_argument("--methods", default=",".join(NAV_METHODS), help="comma list of " + ",".join(NAV_METHODS))
    ap.add_argument("--task", default="nav", choices=["nav", "crawl", "jump"])
    ap.add_argument("--batches", default="1,25,256")
    ap.add_argument("--iterations", type=int, default=200, help="scan iterations per timed chunk")
    ap.add_argument("--baselines", default="replay,hold",
                    help="humanoid raw-env baselines: comma list of replay (the trainer's own window), hold, random")
    ap.add_argument("--physics", default="auto", help="humanoid engines side by side: comma list of auto, mujoco, mjx")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_intermixed_args()
    if a.suite == "throughput":
        bench_throughput(a.task, a.methods.split(","), [int(b) for b in a.batches.split(",")], a.iterations, a.out,
                         a.overrides, tuple(a.baselines.split(",")), tuple(a.physics.split(",")))
        sys.exit(0)
    unknown = [m for m in a.methods.split(",") if m not in NAV_METHODS]
    if unknown:
        sys.exit(f"error: unknown methods {unknown}; choose from {', '.join(NAV_METHODS)}")
    bench_runs({m: NAV_METHODS[m] for m in a.methods.split(",")}, a.overrides, a.out)
