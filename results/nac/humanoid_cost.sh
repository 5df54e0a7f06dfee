#!/usr/bin/env bash
# What NAC's LSTD critic costs on the humanoid beside DCOB: a short jump run of each (4 learners, 60 episodes,
# C MuJoCo, 1 CPU device) -> results/nac/humanoid_cost.md (training throughput, the learner state's size).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
out=$(mktemp -d)
for m in dcob nac; do
  $PY scripts/train.py task=jump method=$m seeds=4 episodes=60 physics=mujoco cpu_devices=1 progress=false \
    checkpoint.enabled=false out="$out" name=$m > "$out/$m.log" 2>&1
done
$PY - "$out" > results/nac/humanoid_cost.md <<'PY'
import json, sys
from pathlib import Path
import wfjax
import jax
out = Path(sys.argv[1])
print("| method | env steps/s (4 learners, 1 CPU device) | train s | learner state [MB] |")
print("|---|---|---|---|")
for m in ("dcob", "nac"):
    s = json.loads((out / m / "summary.json").read_text())
    b = wfjax.batch(task="jump", method=m, seeds=1, episodes=1)
    size = sum(a.size * a.dtype.itemsize for a in jax.tree.leaves(b.init()[0])) / b.n_padded
    print(f"| {m} | {s['env_steps_per_s']:.4g} | {s['train_wall_s']:.1f} | {size / 1e6:.1f} |")
PY
cat results/nac/humanoid_cost.md
