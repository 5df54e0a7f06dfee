#!/usr/bin/env bash
# Fig. 5 on the project's 2-core CPU: jumping and crawling with the default (full-state) basis set,
# tau0 = 0.05 (the best of results/jump_sweep), 4 seeds per method, 1500 s of training per run, two
# runs side by side -> results/{jump,crawl}/<method>/ and the figures fig5a_crawl.png, fig5b_jump.png.
# (About 1 h 45 min in all.)
set -euo pipefail
cd "$(dirname "$0")/.."
common="seeds=4 episodes=100000 learner.tau0=0.05 time_limit_s=1500 progress=false checkpoint.enabled=false cpu_devices=1"
T() { python scripts/train.py task=$task name=$name out=results/$task $common "$@" > "results/$task/$name.log" 2>&1; }
for task in jump crawl; do
  mkdir -p results/$task
  name=dcob T method=dcob & name=wfdcob T method=wfdcob & wait
  name=wf50 T method=wf method.wires=50 & name=wf100 T method=wf method.wires=100 & wait
done
for task in jump crawl; do
  fig=$([ $task = crawl ] && echo fig5a_crawl || echo fig5b_jump)
  python scripts/plot.py --out results/$task/$fig.png --linear-x --zoom-from -1 \
    --title "$task, CPU, full-state BFs, tau0=0.05, 1500 s per run (mean over 4 seeds)" \
    results/$task/dcob:DCOB results/$task/wfdcob:WF-DCOB results/$task/wf50:WF-50 results/$task/wf100:WF-100
  python -m wfjax.io.reporting --quarters results/$task dcob:DCOB wfdcob:WF-DCOB wf50:WF-50 wf100:WF-100 > results/$task/table.md
done
