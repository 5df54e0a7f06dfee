"""CPU time per learner control step of the jump trainer with the C MuJoCo engine through its XLA FFI
handler vs through ``jax.pure_callback`` (``WFJAX_MJ_FFI=0``); process CPU time, so other load on the
machine inflates it less than wall time.

    python -m benchmarks.ffi_vs_callback --batches 1,40 --out results/bench/ffi_vs_callback.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ONE = """
import sys, time, jax, numpy as np
import wfjax
B, method = int(sys.argv[1]), sys.argv[2]
if True:
    run = wfjax.batch("task=jump", f"method={method}", f"seeds={B}", "episodes=1000", "chunk=400",
                      "physics=mujoco", "physics_threads=1")
    carry = run.init(); f, _ = run.compile(carry); carry = jax.block_until_ready(f(carry)); best = 1e9
    for _ in range(3):
        s0 = int(np.asarray(carry[0].env_steps).sum()); t = time.process_time()
        carry = jax.block_until_ready(f(carry)); c = time.process_time() - t
        best = min(best, c / (int(np.asarray(carry[0].env_steps).sum()) - s0))
    print(run.env.engine.ffi, best * 1e6)
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batches", default="1,40")
    p.add_argument("--method", default="dcob")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    rows = []
    for b in [int(x) for x in a.batches.split(",")]:
        for ffi in ("1", "0"):
            out = subprocess.run([sys.executable, "-c", ONE, str(b), a.method], capture_output=True, text=True,
                                 env=dict(os.environ, WFJAX_MJ_FFI=ffi), check=True).stdout.split()[-2:]
            rows.append({"batch": b, "method": a.method, "ffi": out[0] == "True",
                         "cpu_us_per_learner_control_step": round(float(out[1]), 1)})
            print(json.dumps(rows[-1]), flush=True)
    if a.out:
        from wfjax.train.batch import machine
        from wfjax.io.runfiles import atomic_write

        a.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(a.out, json.dumps({"command": "python " + " ".join(sys.argv), "machine": machine(),
                                        "date": time.strftime("%Y-%m-%d %H:%M:%S"), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
