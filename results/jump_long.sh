#!/usr/bin/env bash
# Jumping for longer than Fig. 5's 1500 s (results/fig5_cpu.sh): DCOB against WF-50, the two methods
# that led there, same settings (full-state BFs, tau0 = 0.05, 4 seeds), 3000 s of training each, side by
# side on the 2-core CPU -> results/jump_long/<method>/, fig.png and table.md.
set -euo pipefail
cd "$(dirname "$0")/.."
common="task=jump seeds=4 episodes=100000 learner.tau0=0.05 time_limit_s=3000 out=results/jump_long progress=false checkpoint.enabled=false cpu_devices=1"
mkdir -p results/jump_long
python scripts/train.py method=dcob name=dcob $common > results/jump_long/dcob.log 2>&1 &
python scripts/train.py method=wf method.wires=50 name=wf50 $common > results/jump_long/wf50.log 2>&1 &
wait
python scripts/plot.py --out results/jump_long/fig.png --linear-x --zoom-from -1 \
  --title "jump, CPU, full-state BFs, tau0=0.05, 3000 s per run (mean over 4 seeds)" \
  results/jump_long/dcob:DCOB results/jump_long/wf50:WF-50
python -m wfjax.io.reporting --quarters results/jump_long dcob:DCOB wf50:WF-50 > results/jump_long/table.md
