#!/bin/bash
# The example plug-in task examples/pendulum.py (docs/tasks.md) trained by DCOB with its own defaults:
# 8 seeds x 300 episodes on one CPU device. Run from anywhere in the checkout.
set -e
cd "$(dirname "$0")/../.."
PYTHONPATH=. python scripts/train.py task=examples.pendulum:Pendulum method=dcob seeds=8 cpu_devices=1 \
  out=results/pendulum name=dcob checkpoint.enabled=false overwrite=true "$@"
python - <<'PY'
import numpy as np
r = np.loadtxt("results/pendulum/dcob/returns.csv", delimiter=",", skiprows=1)[:, 1:]
last = r[-100:].mean(0)
print(f"first 50 episodes {r[:50].mean():.3f}; last 100: mean {last.mean():.3f}, learners {last.min():.2f} to {last.max():.2f}")
PY
