#!/usr/bin/env bash
# Jumping on this 2-core CPU with the committed code: 4 methods x 10 seeds, 420 s of training each,
# two runs at a time (results/jump_cpu/<method>/).
set -euo pipefail
cd "$(dirname "$0")/.."
common="task=jump seeds=10 episodes=100000 time_limit_s=420 out=results/jump_cpu progress=false checkpoint.enabled=false cpu_devices=1"
python scripts/train.py method=dcob name=dcob $common &
python scripts/train.py method=wfdcob name=wfdcob $common &
wait
python scripts/train.py method=wf method.wires=50 name=wf50 $common &
python scripts/train.py method=wf method.wires=100 name=wf100 $common &
wait
python scripts/plot.py --out results/jump_cpu/fig5_jump_cpu.png --linear-x --zoom-from -1 \
  --title "jump, CPU, 420 s per run (mean over 10 seeds)" \
  results/jump_cpu/dcob:DCOB results/jump_cpu/wfdcob:WF-DCOB results/jump_cpu/wf50:WF-50 results/jump_cpu/wf100:WF-100
