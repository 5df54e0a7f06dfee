"""Median (min-max) of the rounds in this folder: python results/bench/cpu2_20261221/threads/table.py DIR"""
import collections
import json
import statistics
import sys
from pathlib import Path

rows = collections.defaultdict(list)
for f in sorted(Path(sys.argv[1]).glob("*.json")):
    code, case = f.stem.split("_")[0], f.stem.split("_")[1] + (" devices=1" if "dev1" in f.stem else "")
    for r in json.loads(f.read_text())["rows"]:
        rows[(case, r["method"], code)].append(r)
print("| jump | method | code | control steps/s | overhead vs raw C | Batch threads / raw C threads | rounds |")
print("|---|---|---|---|---|---|---|")
for (case, method, code), rs in sorted(rows.items()):
    rate = [r["trainer_control_steps_per_s"] for r in rs]
    ovh = [100 * r["overhead_vs_raw_c"] for r in rs]
    thr = f"{rs[0]['trainer_physics_threads']} / {rs[0]['raw_c_threads']}"
    print(f"| {case} | {method} | {code} | {statistics.median(rate):,.0f} ({min(rate):,.0f}-{max(rate):,.0f}) | "
          f"{statistics.median(ovh):+.0f} % ({min(ovh):+.0f} to {max(ovh):+.0f}) | {thr} | {len(rs)} |")
