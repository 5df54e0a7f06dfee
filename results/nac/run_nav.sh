#!/usr/bin/env bash
# NAC on the maze beside DCOB and WF-DCOB (Fig. 3, §V): 25 seeds x 1000 episodes at the setting the sweep
# (results/nac/run_nav_sweep.sh) ranked first, sigma0 0.1 and actor_step 0.003, the paper's other settings,
# 2 CPU devices -> results/nac/nav/nac and (the incremental critic) results/nac/nav/nac_td; the figure and tables against results/nav/{dcob,wfdcob,wf20}.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
# nac: the LSTD critic (the maze's default); nac_td: the incremental critic (method.critic=td), the humanoid's
for run in nac:lstd nac_td:td; do
  [ -n "${ONLY:-}" ] && [ "${run%%:*}" != "$ONLY" ] && continue  # ONLY=nac_td: train that run alone
  $PY scripts/train.py method=nac method.critic=${run#*:} method.sigma0=0.1 method.actor_step=0.003 name=${run%%:*} \
    out=results/nac/nav progress=false checkpoint.enabled=false cpu_devices=2 overwrite=true
done
specs="nav/dcob:DCOB nav/wfdcob:WF-DCOB nac/nav/nac:NAC nac/nav/nac_td:NAC-TD nav/wf20:WF-20"
$PY scripts/plot.py --out results/nac/nav/fig3_nac.png --title "navigation (mean over 25 seeds)" \
  $(for s in $specs; do echo "results/$s"; done)
$PY -m wfjax.io.reporting results $specs > results/nac/nav/table.md
{ $PY -m wfjax.io.reporting --claims results $specs; echo
  $PY -m wfjax.io.reporting --claims --reference WF-DCOB results $specs; } > results/nac/nav/claims.md
