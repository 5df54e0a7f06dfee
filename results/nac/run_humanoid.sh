#!/usr/bin/env bash
# NAC on the humanoid at Fig. 5's length beside the committed DCOB and WF-DCOB runs (results/<task>/): 10 seeds,
# jump 12000 / crawl 2000 episodes per learner, C MuJoCo, the task defaults (configs/task/_humanoid.yaml:
# the incremental critic, sigma0 0.1 and actor_step 0.003 of the maze sweep, WF-DCOB's I_R; the learner values
# of DCOB's runs) -> results/nac/<task>/nac. Each call trains for at most S seconds (time_limit_s) and continues
# the run from its checkpoint when its folder exists (bit-identical), so the curves grow over several sittings;
# then it redraws the figure and the claims at equal episodes (the episodes every run has completed).
#   bash results/nac/run_humanoid.sh TASK S [THREADS]   # THREADS: physics_threads (default: all cores)
#   bash results/nac/run_humanoid.sh TASK 0             # no training, only the figure and the tables
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
task=$1; S=$2; threads=${3:-$(nproc)}
episodes=$([ "$task" = jump ] && echo 12000 || echo 2000)
out=results/nac/$task; mkdir -p "$out"
common="time_limit_s=$S physics_threads=$threads progress=false checkpoint.keep=1 cpu_devices=1"
if [ "$S" -gt 0 ]; then
  if [ -f "$out/nac/config.yaml" ]; then
    $PY scripts/train.py resume="$out/nac" episodes=$episodes $common >> "$out/nac.log" 2>&1
  else
    $PY scripts/train.py task=$task method=nac seeds=10 episodes=$episodes physics=mujoco name=nac out=$out \
      $common > "$out/nac.log" 2>&1
  fi
fi
specs="$task/dcob:DCOB $task/wfdcob:WF-DCOB nac/$task/nac:NAC"
$PY scripts/plot.py --out "$out/fig5_nac.png" --linear-x --ci --smooth 50 \
  --title "$task: mean return over 10 seeds, 50-episode average, 95 % CI (C MuJoCo)" \
  $(for s in $specs; do echo "results/${s%%:*}:${s#*:}"; done)
$PY -m wfjax.io.reporting --quarters results $specs > "$out/table.md"
{ $PY -m wfjax.io.reporting --claims results $specs; echo
  $PY -m wfjax.io.reporting --claims --reference WF-DCOB results $specs; } > "$out/claims.md"
