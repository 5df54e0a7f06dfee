"""The markdown table of results/README.md ("16 cores") from the rows streamed to the four calls'
bench.log files (every finished row; the calls returned at most 8 files, so some JSONs are missing);
a configuration measured in two calls shows both, in call order:
trainer control steps/s and overhead over raw C MuJoCo (one Batch of the padded batch on at most 16 threads) per task, learners,
method, machine (call 4 ran on another one: no ratio across machines) and CPU device count. Usage: python results/bench/cpu16_20261221/table.py results/bench/cpu16_20261221"""
import glob
import json
import sys

rows = {}  # (task, learners, method, host, devices) -> the rows in call order (call1_*, call2_*, ...)
for f in sorted(glob.glob(sys.argv[1] + "/call*/bench.log")):
    host = "H200 machine" if "h200host" in f else "H100 machine"  # call 4 ran on another machine
    for line in open(f):
        if line.startswith("{"):
            r = json.loads(line)
            rows.setdefault((r["task"], r["batch"], r["method"], host, r["trainer_devices"]), []).append(r)


def rate(r):
    return f"{r['trainer_control_steps_per_s']:,.0f}".replace(",", " ")


print("| task | learners | method | machine | CPU devices × C threads | trainer control steps/s | vs 1 device | overhead vs raw C |")
print("|---|---|---|---|---|---|---|---|")
for (t, b, m, h, d), rs in sorted(rows.items()):
    one, r = rows.get((t, b, m, h, 1), [None])[0], rs[0]  # the ratio: first rows of each, same machine
    gain = f"{r['trainer_control_steps_per_s'] / one['trainer_control_steps_per_s']:.2f}×" if one else "—"
    over = " / ".join(f"{x['overhead_vs_raw_c'] * 100:+.0f} %" for x in rs)
    print(f"| {t} | {b} | {m} | {h} | {d} × {r['trainer_physics_threads']} | {' / '.join(rate(x) for x in rs)} | {gain} | {over} |")
