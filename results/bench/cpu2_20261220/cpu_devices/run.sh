#!/usr/bin/env bash
# The C MuJoCo jumping trainer on one CPU device (2 C threads) and on cpu_devices=2 (one C thread per
# device's Batch, the default since this change), interleaved rounds; then the table of results/README.md.
# Run from the checkout root (2026-12-20 21:02-21:39 UTC on the 2-core AMD EPYC VM, nothing else running).
set -euo pipefail
D=results/bench/cpu2_20261220/cpu_devices
S() { python scripts/bench.py throughput --task jump --methods dcob,wfdcob --batches "$2" --physics mujoco \
        --iterations 400 --repeats 3 --out "$D/$1.json" "${@:3}"; }
for r in 1 2 3 4 5; do S "d1_b40_r$r" 40; S "d2_b40_r$r" 40 cpu_devices=2; done
for r in 1 2; do S "d1_b1_10_160_r$r" 1,10,160; S "d2_b1_10_160_r$r" 1,10,160 cpu_devices=2; done
# 25 learners, the maze's default batch (added at a48bd6f, 2026-12-20 23:00 UTC, the same VM, nothing else running)
for r in 1 2 3; do S "d1_b25_r$r" 25; S "d2_b25_r$r" 25 cpu_devices=2; done
# 40 learners again, rounds 6-8 (a48bd6f, 2026-12-20 23:03 UTC, the same VM, nothing else running)
for r in 6 7 8; do S "d1_b40_r$r" 40; S "d2_b40_r$r" 40 cpu_devices=2; done
# 10 learners, the humanoid tasks' default batch, rounds 1-3 (d855a98, 2026-12-20 23:51 UTC, the same VM)
for r in 1 2 3; do S "d1_b10_r$r" 10; S "d2_b10_r$r" 10 cpu_devices=2; done
python "$D/table.py" "$D"
