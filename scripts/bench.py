#!/usr/bin/env python
"""Training benchmarks.

    python scripts/bench.py nav [--out results/bench/nav_cpu.json] [key=value ...]

times 25 seeds x 1000 episodes for DCOB, WF-DCOB and WF-10/20/40 on the maze (compile, wall, env
steps/s); extra key=value overrides apply to every case.
"""
import argparse
import sys
from pathlib import Path

from wfjax.bench import NAV_METHODS, bench_runs

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite", choices=["nav"])
    ap.add_argument("--methods", default=",".join(NAV_METHODS), help="comma list of " + ",".join(NAV_METHODS))
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    unknown = [m for m in a.methods.split(",") if m not in NAV_METHODS]
    if unknown:
        sys.exit(f"error: unknown methods {unknown}; choose from {', '.join(NAV_METHODS)}")
    bench_runs({m: NAV_METHODS[m] for m in a.methods.split(",")}, a.overrides, a.out)
