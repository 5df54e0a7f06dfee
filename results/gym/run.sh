#!/usr/bin/env bash
# The MuJoCo locomotion runs: DCOB, WF-DCOB and wire-fitting, 10 seeds each, a budget of 1,000,000
# control steps (Gymnasium env steps) per learner, C MuJoCo on the CPU, then the greedy evaluation.
#   bash results/gym/run.sh RUNS [TIME_LIMIT_S] [ROBOTS] [CPU_DEVICES]
# RUNS: parent folder of the run folders <robot>-<method> (a folder that exists is resumed from its
# latest checkpoint); TIME_LIMIT_S: stop each run after this many seconds of training, with a
# checkpoint (continue by running this again); ROBOTS: default "hopper walker2d". All six runs
# train at once, each on CPU_DEVICES (default 2) XLA CPU devices with one MuJoCo thread each.
# $EXTRA: more overrides for every new run (e.g. EXTRA="learner.tau_decay=0.0002").
set -uo pipefail
RUNS=${1:?RUNS folder}; LIMIT=${2:-}; ROBOTS=${3:-"hopper walker2d"}; DEV=${4:-2}
PY=${PYTHON:-python3}
mkdir -p "$RUNS"
export JAX_PLATFORMS=cpu PYTHONUNBUFFERED=1
# build the C MuJoCo FFI handler once before the runs start side by side
$PY scripts/train.py task=hopper seeds=1 episodes=1 out=/tmp/gym-warm name=w overwrite=true progress=false \
  checkpoint.enabled=false physics=mujoco > "$RUNS/warm.log" 2>&1 || { cat "$RUNS/warm.log"; exit 1; }
for r in $ROBOTS; do
  for m in dcob wfdcob wf; do
    d=$RUNS/$r-$m
    if [ -f "$d/config.yaml" ]; then args=(resume="$d")
    else args=(task="$r" method="$m" seeds=10 episodes=125000 env_steps=1000000 out="$RUNS" name="$r-$m" physics=mujoco ${EXTRA:-})
    fi
    $PY scripts/train.py "${args[@]}" cpu_devices="$DEV" physics_threads=1 checkpoint.keep=1 \
      ${LIMIT:+time_limit_s=$LIMIT} >> "$d.log" 2>&1 &
  done
done
wait
for r in $ROBOTS; do
  for m in dcob wfdcob wf; do
    d=$RUNS/$r-$m
    if grep -q '"stopped_by_time_limit": true' "$d/summary.json"; then echo "$r-$m: not finished"; continue; fi
    $PY scripts/evaluate.py run="$d" episodes=10 >> "$d.log" 2>&1 &
  done
done
wait
tail -n 3 "$RUNS"/*.log
