#!/usr/bin/env bash
# Issue 39 item 5 on the maze (§V): each method's exploration schedule swept with the same budget,
# a 4 x 4 grid of the initial temperature tau0 x its decay per episode tau_decay (tau = tau0 e^(-tau_decay N)),
# 25 seeds per setting (400 learners in one compiled batch per method), 1000 episodes, the paper's
# other settings -> results/schedule_sweep/nav/<method>/ (sweep.md ranks the settings).
#   bash results/schedule_sweep/run_nav.sh [METHOD ...]     (default: dcob wfdcob nac)
# NAC's actor keeps the values its own sweep chose (results/nac/run_nav_sweep.sh): sigma0 0.1, actor_step 0.003.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
common="episodes=1000 out=results/schedule_sweep/nav progress=false checkpoint.enabled=false cpu_devices=2"
grid=("sweep.tau0=[0.01,0.03,0.1,0.3]" "sweep.tau_decay=[0.0003,0.001,0.003,0.01]")
for m in "${@:-dcob wfdcob nac}"; do
  for one in $m; do
    extra=$([ "$one" = nac ] && echo "method.sigma0=0.1 method.actor_step=0.003" || true)
    $PY scripts/train.py method="$one" name="$one" overwrite=true "${grid[@]}" $common $extra
  done
done
