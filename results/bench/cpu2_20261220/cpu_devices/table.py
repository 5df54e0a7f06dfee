"""The markdown table of results/README.md from the JSONs of run.sh: per batch and method, the median
(min-max) trainer control steps/s and overhead over raw C MuJoCo (all cores) of the rounds."""
import glob
import json
import statistics as st
import sys

rows = {}
for f in sorted(glob.glob(sys.argv[1] + "/d*_r*.json")):
    dev = f.split("/")[-1].split("_")[0]
    for r in json.load(open(f))["rows"]:
        rows.setdefault((r["batch"], r["method"], dev), []).append((r["trainer_control_steps_per_s"], r["overhead_vs_raw_c"]))


def rate(v):
    return f"{st.median(x[0] for x in v):,.0f} ({min(x[0] for x in v):,.0f}–{max(x[0] for x in v):,.0f})".replace(",", " ")


def over(v):
    return f"{st.median(x[1] for x in v) * 100:+.0f} % ({min(x[1] for x in v) * 100:+.0f} to {max(x[1] for x in v) * 100:+.0f})"


print("| jump, learners | method | 1 device (2 C threads): control steps/s | overhead vs raw C | `cpu_devices=2` "
      "(1 C thread each): control steps/s | overhead vs raw C | rounds |")
print("|---|---|---|---|---|---|---|")
for b, m in sorted({k[:2] for k in rows}):
    a, c = rows[(b, m, "d1")], rows[(b, m, "d2")]
    print(f"| {b} | {m} | {rate(a)} | {over(a)} | {rate(c)} | {over(c)} | {len(a)} / {len(c)} |")
