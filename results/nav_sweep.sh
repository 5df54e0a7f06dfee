#!/usr/bin/env bash
# The maze (§V) with the step size and temperature the paper tuned "from preliminary experiments":
# a 4 x 4 grid of alpha0 x tau0 around its values (DCOB and WF-DCOB: alpha0 0.7, tau0 0.03), 25 seeds
# per setting (400 learners, one compiled batch per method), 1000 episodes -> results/nav_sweep/<method>/
# (sweep.md: settings ranked by the final mean return; sweep_best.png: the best settings' curves).
set -euo pipefail
cd "$(dirname "$0")/.."
common="episodes=1000 out=results/nav_sweep progress=false checkpoint.enabled=false cpu_devices=2"
grid=("sweep.alpha0=[0.3,0.5,0.7,0.9]" "sweep.tau0=[0.01,0.03,0.1,0.3]")
python scripts/train.py method=dcob name=dcob "${grid[@]}" $common
python scripts/train.py method=wfdcob name=wfdcob "${grid[@]}" $common
