#!/usr/bin/env bash
# C MuJoCo's threads following the run's mesh (56fc722, 759afe1, and the bench's per-Batch thread record)
# against the code before (08d4fa4, checked out with `git worktree add /tmp/before 08d4fa4`), interleaved
# rounds, jump: 10 learners with devices=1 under cpu_devices=2 (the mesh uses one of the process's two CPU
# devices: its Batch had half the cores before) and 1 learner on one CPU device (its Batch ran 2 threads
# for 1 simulation before). Run from the checkout root; 2026-12-21 on the 2-core AMD EPYC VM, nothing else running.
set -euo pipefail
D=$PWD/results/bench/cpu2_20261221/threads
S() { (cd "$1" && python scripts/bench.py throughput --task jump --methods dcob,wfdcob --batches "$3" --physics mujoco \
        --iterations 400 --repeats 3 --out "$D/$2.json" "${@:4}"); }
for r in 1 2 3; do
  S /tmp/before "before_b10_dev1_r$r" 10 cpu_devices=2 devices=1; S "$PWD" "after_b10_dev1_r$r" 10 cpu_devices=2 devices=1
done
for r in 1 2 3; do S /tmp/before "before_b1_r$r" 1 cpu_devices=1; S "$PWD" "after_b1_r$r" 1 cpu_devices=1; done
