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
