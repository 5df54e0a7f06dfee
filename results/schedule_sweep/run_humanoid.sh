#!/usr/bin/env bash
# Issue 39 item 5 on the humanoid (§VI-C) at a quarter of Fig. 5's length: each method's exploration schedule swept
# with the same budget, a 2 x 3 grid of the initial temperature tau0 x its decay per episode tau_decay
# (tau = tau0 e^(-tau_decay N)): the task's reference schedule and decays two and four times faster, 3 seeds per
# setting (18 learners in one compiled batch per method), C MuJoCo, the task's other defaults
# -> results/schedule_sweep/TASK/<method>/ (sweep.md ranks the settings); then each method at its best schedule
# (fairness.md, best.png).
#   jump:  tau0 {0.5, 5} x tau_decay {0.001, 0.002, 0.004}, 3000 episodes (Fig. 5: 12000)
#   crawl: tau0 {0.5, 5} x tau_decay {0.004, 0.008, 0.016}, 500 episodes (Fig. 5: 2000)
#   bash results/schedule_sweep/run_humanoid.sh TASK [THREADS] [METHOD ...]   (default: all cores; dcob wfdcob nac)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python}
task=${1:-}; threads=${2:-$(nproc)}; shift $(( $# < 2 ? $# : 2 ))
case $task in
  jump)  episodes=3000; decays="0.001,0.002,0.004"; shared="tau0=5,tau_decay=0.001" ;;
  crawl) episodes=500;  decays="0.004,0.008,0.016"; shared="tau0=5,tau_decay=0.004" ;;
  *) echo "run_humanoid.sh: TASK must be jump or crawl, got '$task'" >&2; exit 2 ;;
esac
out=results/schedule_sweep/$task
common="task=$task seeds=3 episodes=$episodes physics=mujoco physics_threads=$threads out=$out
        progress=false checkpoint.enabled=false cpu_devices=1"
grid=("sweep.tau0=[0.5,5]" "sweep.tau_decay=[$decays]")
for m in "${@:-dcob wfdcob nac}"; do
  for one in $m; do
    $PY scripts/train.py method="$one" name="$one" overwrite=true "${grid[@]}" $common
    rm -f "$out/$one/terms.csv"  # the per-episode reward terms (about 1 MB per sweep) are not kept
  done
done
present=$(for m in dcob:DCOB wfdcob:WF-DCOB nac:NAC; do [ ! -f "$out/${m%%:*}/returns.csv" ] || echo "$m"; done)
$PY -m benchmarks.schedule_fairness "$out" $present --shared "$shared" --figure "$out/best.png" > "$out/fairness.md"
