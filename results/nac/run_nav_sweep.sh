#!/usr/bin/env bash
# NAC's own hyper-parameters on the maze (§V), under the budget results/nav_sweep.sh gave DCOB and WF-DCOB:
# a 4 x 4 grid of the actor's initial noise sigma0 x its step size actor_step, 25 seeds per setting
# (400 learners in one compiled batch), 1000 episodes, the paper's other settings -> results/nac/nav_sweep/
# (sweep.md ranks the settings by the final mean return).
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
$PY scripts/train.py method=nac name=nav_sweep out=results/nac overwrite=true episodes=1000 progress=false \
  checkpoint.enabled=false cpu_devices=2 "sweep.method.sigma0=[0.1,0.3,0.5,1.0]" \
  "sweep.method.actor_step=[0.003,0.01,0.03,0.1]"
