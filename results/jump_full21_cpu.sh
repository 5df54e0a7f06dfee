#!/usr/bin/env bash
# Jumping on this 2-core CPU with the full-state basis set (the default since the BF study) at the
# best temperature of results/jump_sweep (tau0 = 0.05), 4 seeds, 1500 s of training per method, the
# two runs side by side (results/jump_full21/<method>/). Compare with the tau0=0.05 learners of
# results/jump_sweep (joint-angle set, 2100 s).
set -euo pipefail
cd "$(dirname "$0")/.."
common="task=jump seeds=4 episodes=100000 learner.tau0=0.05 time_limit_s=1500 out=results/jump_full21 progress=false checkpoint.enabled=false"
python scripts/train.py method=dcob name=dcob $common &
python scripts/train.py method=wfdcob name=wfdcob $common &
wait
python scripts/plot.py --out results/jump_full21/fig5b_full21.png --linear-x --zoom-from -1 \
  --title "jump, CPU, full-state BFs, tau0=0.05, 1500 s per run (mean over 4 seeds)" \
  results/jump_full21/dcob:DCOB results/jump_full21/wfdcob:WF-DCOB
