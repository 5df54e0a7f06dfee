#!/usr/bin/env bash
# Regenerates results/nav_wfdcob_gap/table.md: navigation WF-DCOB with the reference agent's
# temperature (tau0 0.1, decay 0.005), 25 seeds x 200 episodes per run, one reference difference at
# a time, then all of them together (3 master seeds), with DCOB for comparison. Run folders go to
# runs/nav_wfdcob_gap/ (not committed). About 20 s per run on 2 CPU cores, 24 runs.
# Usage: results/nav_wfdcob_gap/run.sh [python]   (default: python on PATH)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${1:-python}
export PYTHONPATH=${PYTHONPATH:-.}
OUT=runs/nav_wfdcob_gap
BF=${REF_BF:-../shared/data/maze2d_ngnet64.dat}   # the reference's maze basis set (ngnet222g.dat)
common="learner.tau0=0.1 learner.tau_decay=0.005 episodes=200 seeds=25 out=$OUT progress=false checkpoint.enabled=false cpu_devices=1"
LOOP="loop.finish_action=true loop.bootstrap_terminal=true loop.select_before_update=true"
# every setting of the reference's maze2d/ql_wfdcob1.agent that wfjax has as an option
REF="method.grad_clip=100 method.interval_unit_from=target method.norm=max method.project_norm=l2 method.dn_floor=std bf=$BF $LOOP"
DREF="method.norm=max method.dn_floor=std bf=$BF $LOOP"   # ... and of ql_dcob_q1.agent

run() {  # run METHOD NAME OVERRIDES...
  local method=$1 name=$2; shift 2
  echo "== $method $name: $*" >&2
  $PY scripts/train.py method=$method $common name=$name "$@" > /dev/null
}

run wfdcob base
run wfdcob base_s1 seed=1
run wfdcob gclip100 method.grad_clip=100
run wfdcob target method.interval_unit_from=target
run wfdcob maxnorm method.norm=max
run wfdcob maxnorm_pl2 method.norm=max method.project_norm=l2
run wfdcob std method.dn_floor=std
run wfdcob bfref bf=$BF
run wfdcob finish loop.finish_action=true
run wfdcob bootstrap loop.bootstrap_terminal=true
run wfdcob selbefore loop.select_before_update=true
run wfdcob loopref $LOOP
for s in 0 1 2; do run wfdcob allref_s$s $REF seed=$s; done
run wfdcob allref_pmax $REF method.project_norm=max
run wfdcob allref_gclip1 $REF method.grad_clip=1
run wfdcob allref_centre $REF method.interval_unit_from=centre
run dcob dcob
for s in 0 1 2; do run dcob dcob_ref_s$s $DREF seed=$s; done
for s in 0 1 2; do run dcob dcob_ref_acc_s$s $DREF method.trace_max=.inf seed=$s; done

O=$OUT
{
  echo "| run | learners | episodes 1-50 | 51-100 | 101-200 |"
  echo "|---|---|---|---|---|"
  $PY results/nav_wfdcob_gap/windows.py \
    "$O/base:WF-DCOB, wfjax defaults" "$O/base_s1:defaults, seed=1" \
    "$O/gclip100:method.grad_clip=100" "$O/target:method.interval_unit_from=target" \
    "$O/maxnorm:method.norm=max" "$O/maxnorm_pl2:method.norm=max method.project_norm=l2" \
    "$O/std:method.dn_floor=std" "$O/bfref:reference basis set (bf=)" \
    "$O/finish:loop.finish_action=true" "$O/bootstrap:loop.bootstrap_terminal=true" \
    "$O/selbefore:loop.select_before_update=true" "$O/loopref:the three loop options" \
    "$O/allref_s0:all reference settings (seed 0)" "$O/allref_s1:all reference settings (seed 1)" \
    "$O/allref_s2:all reference settings (seed 2)" \
    "$O/allref_s0+$O/allref_s1+$O/allref_s2:**all reference settings, seeds 0-2 pooled**" \
    "$O/allref_pmax:all reference, but method.project_norm=max" \
    "$O/allref_gclip1:all reference, but method.grad_clip=1" \
    "$O/allref_centre:all reference, but method.interval_unit_from=centre" \
    "$O/dcob:DCOB, wfjax defaults" \
    "$O/dcob_ref_s0+$O/dcob_ref_s1+$O/dcob_ref_s2:DCOB, all reference settings, seeds 0-2" \
    "$O/dcob_ref_acc_s0+$O/dcob_ref_acc_s1+$O/dcob_ref_acc_s2:DCOB, all reference, accumulating traces, seeds 0-2"
} > results/nav_wfdcob_gap/table.md
cat results/nav_wfdcob_gap/table.md
