"""The markdown table of results/README.md ("16 cores") from the rows streamed to the three calls'
bench.log files (every finished row; the calls returned at most 8 files, so some JSONs are missing);
a configuration measured in two calls shows both, in call order:
trainer control steps/s and overhead over raw C MuJoCo (one Batch on all 16 cores) per task, learners,
method and CPU device count. Usage: python results/bench/cpu16_20261221/table.py results/bench/cpu16_20261221"""
import glob
import json
import sys

rows = {}  # (task, learners, method, devices) -> the rows in call order (call1_*, call2_*, call3_*)
for f in sorted(glob.glob(sys.argv[1] + "/call*/bench.log")):
    for line in open(f):
        if line.startswith("{"):
            r = json.loads(line)
            rows.setdefault((r["task"], r["batch"], r["method"], r["trainer_devices"]), []).append(r)


def rate(r):
    return f"{r['trainer_control_steps_per_s']:,.0f}".replace(",", " ")


print("| task | learners | method | CPU devices × C threads | trainer control steps/s | vs 1 device | overhead vs raw C |")
print("|---|---|---|---|---|---|---|")
for (t, b, m, d), rs in sorted(rows.items()):
    one, r = rows.get((t, b, m, 1), [None])[0], rs[0]  # the ratio: first rows of each (same call where both are)
    gain = f"{r['trainer_control_steps_per_s'] / one['trainer_control_steps_per_s']:.2f}×" if one else "—"
    over = " / ".join(f"{x['overhead_vs_raw_c'] * 100:+.0f} %" for x in rs)
    print(f"| {t} | {b} | {m} | {d} × {r['trainer_physics_threads']} | {' / '.join(rate(x) for x in rs)} | {gain} | {over} |")
