#!/usr/bin/env bash
# Fig. 5 at length (issue 13): DCOB, WF-DCOB, WF-50, WF-100, 10 seeds each, with the defaults decided by
# results/humanoid_fidelity (reference PD gains, the 300-unit bubble set), C MuJoCo physics (physics=mujoco).
# Targets: jump 5000 episodes per learner, crawl 2000 (EPISODES=N: N; a run of fewer is extended to N,
# with the results of a run asked for N from the start). Each call trains every run of TASK for at most S
# seconds (time_limit_s) and continues a run from its checkpoint when its folder exists (resume is
# bit-identical), so the curves grow over several sittings; then it redraws the figure and the tables.
#   [EPISODES=N] bash results/fig5_long.sh TASK S [P] [METHODS]   # P runs side by side (default 2), each
#                                                    # with physics_threads = cores / P; METHODS default all four
#                                                    # (nac: the natural actor-critic of issue 39, docs/nac.md)
#   bash results/fig5_long.sh TASK 0                 # S = 0: no training, only the figure and tables
set -euo pipefail
cd "$(dirname "$0")/.."
task=$1; S=$2; P=${3:-2}; methods=${4:-dcob wfdcob wf50 wf100}
episodes=${EPISODES:-$([ "$task" = jump ] && echo 5000 || echo 2000)}
threads=$(( $(nproc) / P > 0 ? $(nproc) / P : 1 ))
out=results/$task; mkdir -p "$out"
args() { case $1 in dcob) echo method=dcob;; wfdcob) echo method=wfdcob;; wf50) echo method=wf method.wires=50;;
         wf100) echo method=wf method.wires=100;; nac) echo method=nac;; esac; }
one() {
  local m=$1 common="time_limit_s=$S physics_threads=$threads progress=false checkpoint.keep=1 cpu_devices=1"
  if [ -f "$out/$m/config.yaml" ]; then
    python scripts/train.py resume="$out/$m" episodes=$episodes $common >> "$out/$m.log" 2>&1
  else
    python scripts/train.py task=$task $(args $m) seeds=10 episodes=$episodes physics=mujoco name=$m out=$out \
      $common > "$out/$m.log" 2>&1
  fi
}
running=0
[ "$S" -gt 0 ] && for m in $methods; do
  one "$m" & running=$((running + 1))
  if [ $running -ge "$P" ]; then wait -n; running=$((running - 1)); fi
done
wait
fig=$([ "$task" = crawl ] && echo fig5a_crawl || echo fig5b_jump)
present=$(for m in dcob:DCOB wfdcob:WF-DCOB wf50:WF-50 wf100:WF-100 nac:NAC; do [ ! -f "$out/${m%%:*}/returns.csv" ] || echo "$out/${m%%:*}:${m#*:}"; done)
python scripts/plot.py --out "$out/$fig.png" --linear-x --ci --smooth 50 --title "$task: mean return over 10 seeds, 50-episode average, 95 % CI (C MuJoCo, reference gains, bubble300)" $present
specs=$(for p in $present; do echo "${p#$out/}"; done)
python -m wfjax.io.reporting --quarters "$out" $specs > "$out/table.md"
{ python -m wfjax.io.reporting --claims "$out" $specs; echo
  python -m wfjax.io.reporting --claims --reference WF-DCOB "$out" $specs; } > "$out/claims.md"
