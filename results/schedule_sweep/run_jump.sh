#!/usr/bin/env bash
# Issue 39 item 5 on jumping (§VI-C) at a shorter length: each method's exploration schedule swept with the same
# budget, a 2 x 3 grid of the initial temperature tau0 x its decay per episode tau_decay (tau = tau0 e^(-tau_decay N);
# the reference jump schedule 5, 0.001 among them), 3 seeds per setting (18 learners in one compiled batch per
# method), 3000 episodes (Fig. 5: 12000), C MuJoCo, the task's other defaults -> results/schedule_sweep/jump/<method>/
# (sweep.md ranks the settings); then each method at its best schedule (fairness.md, best.png).
#   bash results/schedule_sweep/run_jump.sh [THREADS] [METHOD ...]   (default: all cores; dcob wfdcob nac)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
threads=${1:-$(nproc)}; shift || true
common="task=jump seeds=3 episodes=3000 physics=mujoco physics_threads=$threads out=results/schedule_sweep/jump
        progress=false checkpoint.enabled=false cpu_devices=1"
grid=("sweep.tau0=[0.5,5]" "sweep.tau_decay=[0.001,0.002,0.004]")
for m in "${@:-dcob wfdcob nac}"; do
  for one in $m; do
    $PY scripts/train.py method="$one" name="$one" overwrite=true "${grid[@]}" $common
  done
done
present=$(for m in dcob:DCOB wfdcob:WF-DCOB nac:NAC; do [ ! -f "results/schedule_sweep/jump/${m%%:*}/returns.csv" ] || echo "$m"; done)
$PY -m benchmarks.schedule_fairness results/schedule_sweep/jump $present --shared tau0=5,tau_decay=0.001 \
  --figure results/schedule_sweep/jump/best.png > results/schedule_sweep/jump/fairness.md
