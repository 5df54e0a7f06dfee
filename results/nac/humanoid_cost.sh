#!/usr/bin/env bash
# What NAC's critics cost on the humanoid beside DCOB: a short jump run of each (4 learners, 60 episodes,
# C MuJoCo, 1 CPU device; nac: the LSTD critic, nac-td: the incremental one, method.critic=td) -> results/nac/humanoid_cost.md (training throughput, the learner state's size).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
out=$(mktemp -d)
for m in dcob nac nac-td; do
  extra=$(case $m in nac) echo "method=nac method.critic=lstd";; nac-td) echo "method=nac method.critic=td";;
           *) echo "method=$m";; esac)
  $PY scripts/train.py task=jump $extra seeds=4 episodes=60 physics=mujoco cpu_devices=1 progress=false \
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
for m in ("dcob", "nac", "nac-td"):
    s = json.loads((out / m / "summary.json").read_text())
    extra = {"nac": ["method.critic=lstd"], "nac-td": ["method.critic=td"]}.get(m, [])
    b = wfjax.batch(*extra, task="jump", method=m.split("-")[0], seeds=1, episodes=1)
    size = sum(a.size * a.dtype.itemsize for a in jax.tree.leaves(b.init()[0])) / b.n_padded
    print(f"| {m} | {s['env_steps_per_s']:.4g} | {s['train_wall_s']:.1f} | {size / 1e6:.1f} |")
PY
cat results/nac/humanoid_cost.md
