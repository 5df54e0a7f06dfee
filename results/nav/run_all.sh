#!/usr/bin/env bash
# Reproduces results/nav/ (Fig. 3): 25 seeds x 1000 episodes per method, paper settings (§V), on 2 CPU devices
# (the training default on the 2-core machine that made them; pinned, so any machine gives these numbers).
set -euo pipefail
cd "$(dirname "$0")/../.."
common="out=results/nav progress=false checkpoint.enabled=false cpu_devices=2 overwrite=true"
python scripts/train.py method=dcob name=dcob $common
python scripts/train.py method=wfdcob name=wfdcob $common
for w in 10 20 40; do python scripts/train.py method=wf method.wires=$w name=wf$w $common; done
python scripts/plot.py --out results/nav/fig3.png --title "navigation (mean over 25 seeds)" \
  results/nav/dcob:DCOB results/nav/wfdcob:WF-DCOB results/nav/wf10:WF-10 results/nav/wf20:WF-20 results/nav/wf40:WF-40
python -m wfjax.io.reporting results/nav dcob:DCOB wfdcob:WF-DCOB wf10:WF-10 wf20:WF-20 wf40:WF-40 > results/nav/table.md
