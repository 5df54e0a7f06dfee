#!/usr/bin/env bash
# Jumping on this 2-core CPU: a sweep over the initial Boltzmann temperature tau0 (the paper leaves it
# open; the reference uses 5) for DCOB and WF-DCOB, 4 seeds per setting (12 learners per run, one
# compiled batch), 2100 s of training each, the two runs side by side (results/jump_sweep/<method>/).
set -euo pipefail
cd "$(dirname "$0")/.."
common="task=jump seeds=4 episodes=100000 time_limit_s=2100 out=results/jump_sweep progress=false checkpoint.enabled=false cpu_devices=1"
python scripts/train.py method=dcob name=dcob "sweep.tau0=[0.05,0.5,5]" $common &
python scripts/train.py method=wfdcob name=wfdcob "sweep.tau0=[0.05,0.5,5]" $common &
wait
