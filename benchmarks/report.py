"""Render the engineering report, results/engineering.md, from the committed measurements.

Every table of the report is computed here from the JSON and CSV files under ``results/bench/`` that
the benchmarks wrote (each names its command); no number is typed by hand. Run from the checkout root:

    python -m benchmarks.report            # (re)write results/engineering.md
    python -m benchmarks.report --check    # exit 1 when the committed report differs from the rendering

``tests/test_report.py`` runs the check, so a change of a measurement file or of this script that is not
rendered into the report fails the tests.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REPORT = Path("results/engineering.md")
BENCH = Path("results/bench")
TESTS = BENCH / "tests"


# --------------------------------------------------------------------------------------------- format


def num(x: float) -> str:
    """A rate or count for a table: integers grouped by thin spaces below 1e7, three digits above."""
    if x is None:
        return ""
    if abs(x) >= 1e7:
        return f"{x:.3g}".replace("e+0", "e").replace("e+", "e")
    if abs(x) >= 100:
        return f"{x:,.0f}".replace(",", " ")
    return f"{x:.3g}"


def secs(x: float) -> str:
    return "" if x is None else f"{x:.2f}"


def pct(x: float | None) -> str:
    """A relative overhead (0.25 -> '+25 %')."""
    return "" if x is None else f"{100 * x:+.0f} %"


def spread(values: list[float], fmt=num) -> str:
    """Median (min–max) of the rounds, or the one value."""
    if len(values) == 1:
        return fmt(values[0])
    return f"{fmt(statistics.median(values))} ({fmt(min(values))}–{fmt(max(values))})"


def pct_spread(values: list[float]) -> str:
    """Median (min to max) of relative overheads, in per cent."""
    v = [100 * x for x in values]
    if len(v) == 1:
        return f"{v[0]:+.0f} %"
    return f"{statistics.median(v):+.0f} % ({min(v):+.0f} to {max(v):+.0f})"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def machine(m: dict) -> str:
    """The machine a file was measured on, as its JSON records it."""
    if m.get("device_kind") and m.get("jax_backend") == "gpu":
        return m["device_kind"]
    if m.get("platform") == "gpu":
        return m.get("device", "GPU")
    cpu = m.get("cpu_model")
    return f"CPU, {m.get('cpu_count')} cores" + (f" ({cpu})" if cpu else "")


def load(path: Path) -> dict:
    return json.loads(path.read_text())


def source(*paths: Path) -> str:
    return "Source: " + ", ".join(f"`{p.as_posix()}`" for p in paths) + "."


def command_of(path: Path, data: dict) -> str:
    cmd = data.get("command")
    return f"`{path.as_posix()}`" + (f" (`{cmd}`)" if cmd else "")


# ------------------------------------------------------------------------------------------- sections


def nav_end_to_end(root: Path) -> str:
    files = [BENCH / "nav_cpu.json", BENCH / "nav_cpu_2devices.json"]
    rows = []
    for f in files:
        d = load(root / f)
        for name, r in d["results"].items():
            rows.append([name, d["machine"]["devices"], secs(r["compile_s"]), secs(r["train_wall_s"]),
                         secs(r["total_wall_s"]), num(r["env_steps_per_s"]), f"{r['final_mean_return']:.4f}"])
    head = ["method", "CPU devices", "compile s", "train s", "compile + train s", "env steps/s", "final mean return"]
    return "\n\n".join([
        "The maze with each method's paper settings, 25 seeds × 1000 episodes in one batch "
        "(`python scripts/bench.py nav --out FILE [cpu_devices=2]`); env steps/s counts learner control steps. "
        f"Machine: {machine(load(root / files[0])['machine'])}.",
        table(head, rows), source(*files)])


def gpu_trainer(root: Path) -> str:
    files = sorted((root / BENCH / "gpu_final_h100").glob("*_trainer_gpu*.json")) + \
        sorted((root / BENCH / "gpu_final_h200").glob("*_trainer_gpu*.json"))
    rows, nav = [], []
    for f in files:  # sorted below by card, task, method, learners
        d = load(f)
        for r in d["rows"]:
            card = machine(d["machine"])
            if r["n_substeps"] == 1:  # a task without physics substeps (the maze): its own table
                nav.append([card, r["method"], num(r["batch"]), num(r["trainer_control_steps_per_s"]),
                            num(r["raw_hold_control_steps_per_s"])])
                continue
            rows.append([card, r["task"], r["method"], r["batch"], num(r["trainer_control_steps_per_s"]),
                         num(r["trainer_physics_steps_per_s"]), pct(r.get("overhead_vs_replay")),
                         pct(r.get("overhead_vs_replay_chunk_rate")), pct(r.get("overhead_vs_hold"))])
    rows = [r[:3] + [num(r[3])] + r[4:] for r in sorted(rows, key=lambda r: tuple(r[:4]))]
    rel = [f.relative_to(root) for f in files]
    return "\n\n".join([
        "The trainer with MJX on one GPU (`bash benchmarks/gpu_session.sh full`, `rest`, `min`), control "
        "steps/s of all learners together. The overheads compare the trainer with the bare env replaying "
        "the trainer's own recorded window (the same window timed both ways; the trainer's steady chunks "
        "against the replay) and with standing robots; a blank: not measured (at the largest batch the card "
        "holds no second carry for the replay). Measured with the earlier 202-unit BF set for the humanoid "
        "(the default is now 300 units, so θ and its trace are larger).",
        table(["card", "task", "method", "learners", "trainer control steps/s", "physics steps/s",
               "vs replay, same window", "vs replay, steady chunks", "vs standing robots"], rows),
        "The maze on the same card (the bare env standing still for comparison):",
        table(["card", "method", "learners", "trainer control steps/s", "bare env steps/s"], nav),
        source(*rel)])


def humanoid_env(root: Path) -> str:
    files = [BENCH / "humanoid_env_cpu.json", BENCH / "gpu_before_h100" / "humanoid_env_gpu.json",
             BENCH / "gpu_final_h100" / "humanoid_env_gpu_32768.json",
             BENCH / "gpu_session1_h200" / "humanoid_env_gpu.json"]
    rows = []
    for f in files:
        d = load(root / f)
        where = machine(d["machine"])
        for r in d["mjx"]:
            mb = f" (micro-batches of {r.get('microbatch')})" if r.get('microbatch', r['batch']) != r['batch'] else ""
            rows.append([where, "MJX", num(r["batch"]) + mb, num(r["physics_steps_per_s"]), secs(r["compile_s"])])
        for r in d.get("c_mujoco", []):
            rows.append([where, f"C MuJoCo, {r['threads']} thread(s)", "1", num(r["physics_steps_per_s"]), ""])
    return "\n\n".join([
        "The bare crawling env under `jit(vmap(step))`, standing robots (`python -m benchmarks.humanoid_env "
        "--batches ...`): physics steps/s of the whole batch (5 per control step); each file's `env` field gives the env's "
        "settings.",
        table(["machine", "engine", "batch", "physics steps/s", "compile s"], rows), source(*files)])


def throughput_rows(d: dict, physics: str = "") -> list[list[str]]:
    """One row per measured case of ``scripts/bench.py throughput`` (files from before the ``physics``
    field name their engine by ``physics``)."""
    return [[r["task"], r["method"], r["batch"], r.get("physics", physics), num(r["trainer_control_steps_per_s"]),
             secs(r.get("trainer_compile_s")), pct(r.get("overhead_vs_raw_c")), pct(r.get("overhead_vs_replay")),
             pct(r.get("overhead_vs_hold"))] for r in d["rows"]]


THROUGHPUT_HEAD = ["task", "method", "learners", "physics", "trainer control steps/s", "compile s",
                   "vs raw C MuJoCo", "vs replay", "vs standing"]


def cpu_trainer(root: Path) -> str:
    files = [BENCH / "cpu2_20261220" / n for n in ("jump_mujoco.json", "crawl_mujoco.json",
                                                   "jump40_mujoco_vs_mjx.json")]
    parts = ["The trainer on the project's 2-core CPU with both engines (`python scripts/bench.py throughput "
             "...`, one CPU device, best of the repeats). \"vs raw C MuJoCo\" is the trainer's time over C "
             "MuJoCo alone replaying the same window on every core: what learning and the loop add. A virtual "
             "machine's speed moves between sittings, so compare rows of one table only."]
    for f in files:
        d = load(root / f)
        parts += [f"{command_of(f, d)}, {machine(d['machine'])}:", table(THROUGHPUT_HEAD, throughput_rows(d))]
    b1, b = BENCH / "jump_trainer_cpu_b1.json", BENCH / "jump_trainer_cpu.json"
    rows = throughput_rows(load(root / b1), "mjx") + [r for r in throughput_rows(load(root / b), "mjx") if r[2] != 1]
    parts += ["MJX on the same CPU (jump; micro-batches of 32 learners; the batch-1 rows of "
              f"`{b.as_posix()}` are superseded by `{b1.as_posix()}`):", table(THROUGHPUT_HEAD, rows),
              source(b1, b)]
    return "\n\n".join(parts)


def cpu_devices_study(root: Path) -> str:
    folder = BENCH / "cpu2_20261220" / "cpu_devices"
    rows = defaultdict(list)
    for f in sorted((root / folder).glob("d*_r*.json")):
        dev = f.name.split("_")[0]
        for r in load(f)["rows"]:
            rows[(r["batch"], r["method"], dev)].append(r)
    out = []
    for b, m in sorted({k[:2] for k in rows}):
        a, c = rows[(b, m, "d1")], rows[(b, m, "d2")]
        out.append([b, m, spread([r["trainer_control_steps_per_s"] for r in a]),
                    pct_spread([r["overhead_vs_raw_c"] for r in a]),
                    spread([r["trainer_control_steps_per_s"] for r in c]),
                    pct_spread([r["overhead_vs_raw_c"] for r in c]),
                    f"{len(a)} / {len(c)}"])
    return "\n\n".join([
        "Jumping on the 2-core CPU with one CPU device against one per core (`cpu_devices=2`), interleaved "
        f"rounds (`bash {folder.as_posix()}/run.sh`), median (min–max) over the rounds. With one device the "
        "learners' decisions run on one core; with two, each core trains its own block of learners and "
        "steps it in its own C MuJoCo batch.",
        table(["learners", "method", "1 device: control steps/s", "vs raw C", "2 devices: control steps/s",
               "vs raw C", "rounds"], out), source(folder)])


def cpu16_study(root: Path) -> str:
    folder = BENCH / "cpu16_20261221"
    rows = defaultdict(list)
    for f in sorted((root / folder).glob("call*/bench.log")):
        host = "second machine" if "h200host" in str(f) else "first machine"
        for line in f.read_text().splitlines():
            if line.startswith("{"):
                r = json.loads(line)
                rows[(r["task"], r["batch"], r["method"], host, r["trainer_devices"])].append(r)
    out = []
    for (t, b, m, h, d), rs in sorted(rows.items()):
        one = rows.get((t, b, m, h, 1), [None])[0]
        gain = f"{rs[0]['trainer_control_steps_per_s'] / one['trainer_control_steps_per_s']:.2f}×" if one else "—"
        out.append([t, b, m, h, f"{d} × {rs[0]['trainer_physics_threads']}",
                    " / ".join(num(r["trainer_control_steps_per_s"]) for r in rs), gain,
                    " / ".join(pct(r["overhead_vs_raw_c"]) for r in rs)])
    return "\n\n".join([
        "The C MuJoCo trainer on the 16 CPU cores of a GPU machine (no GPU used; `bash "
        "benchmarks/cpu16_session.sh ...`, commands in "
        f"`{folder.as_posix()}/commands.md`), by CPU device count (`cpu_devices=1`, `2`, `4`, `auto` = one per "
        "core, at most one per learner) × C threads per device. One configuration measured twice shows both "
        "values. Two machines of the same kind were used; ratios are within one machine.",
        table(["task", "learners", "method", "machine", "CPU devices × C threads", "trainer control steps/s",
               "vs 1 device", "vs raw C"], out), source(folder)])


STARTUP_PHASES = ["total", "training (chunks)", "compile", "init", "config", "imports (eager, before config)",
                  "checkpoint", "logs + curve.png", "greedy rollouts + map.png"]
STARTUP_FILES = ["cpu2_20261221_nav_warm_gc_command.json", "cpu2_20261221_nav_warm_gc_default.json",
                 "cpu2_20261221_warm_default_auto_a16c995.json", "cpu2_20261220_warm_cpu_devices_1_cceeda5.json",
                 "cpu2_20261220_jump_warm_model_key.json"]


def startup(root: Path) -> str:
    folder = BENCH / "startup"
    rows = []
    for name in STARTUP_FILES:
        d = load(root / folder / name)
        med = d["median"]
        label = " ".join(d.get("overrides") or []) or "default"
        rows.append([f"`{name}`", label, d.get("cache", ""), d.get("gc", "default"), len(d.get("runs", []))]
                    + [secs(med.get(p)) for p in STARTUP_PHASES])
    return "\n\n".join([
        "The default `wfjax-train` run (WF-DCOB on the maze, 25 seeds × 1000 episodes) from a fresh "
        "interpreter, split by phase (`python -m benchmarks.startup_time --repeat N --cache warm [--gc "
        "default|command] [key=value ...] --json FILE`), median of the runs in seconds, on the project's "
        "2-core CPU. \"warm\": the compiled programs are in the persistent cache from an earlier run. gc "
        "\"command\" is the collector setting of the installed commands, \"default\" Python's own. The CPU's "
        "speed varied between files; compare phases within a row.",
        table(["file", "options", "cache", "gc", "runs"] + STARTUP_PHASES, rows),
        f"Every file of `{folder.as_posix()}/` holds such a measurement; the rows above are the latest of "
        "each kind (the others are discussed in [the history](history.md#start-up-time))."])


def processes(root: Path) -> str:
    f = BENCH / "processes" / "cpu2_20261221_nav_default.json"
    d = load(root / f)
    by = defaultdict(list)
    for r in d["rows"]:
        by[r["kind"]].append(r)
    rows = [[k, spread([r["train_wall_s"] for r in rs], secs), spread([r["wall_s"] for r in rs], secs), len(rs)]
            for k, rs in by.items()]
    return "\n\n".join([
        "The default maze run as one process with two CPU devices, as two processes of one device each "
        "(`distributed.*`, over localhost), and as the same two processes each pinned to its own core, on "
        f"the 2-core CPU ({command_of(f, d)}); median (min–max) over the rounds. All three train "
        "bit-identical logs.",
        table(["how", "training s", "command wall s", "rounds"], rows), source(f)])


def suite_against_base(root: Path) -> str:
    folder = BENCH / "against_base"
    suite, start = [], []
    for f in sorted((root / folder).glob("*.csv")):
        with f.open() as fh:
            recs = list(csv.DictReader(fh))
        by = defaultdict(list)
        for r in recs:
            by[(r["checkout"], r["commit"])].append(r)
        for (co, commit), rs in sorted(by.items()):
            s = [float(r["seconds"]) for r in rs]
            if rs[0]["what"] == "suite":
                suite.append([f"`{f.name}`", co, commit, spread(s, secs), rs[0]["detail"].split(" in ")[0]])
            else:
                warm = s[1:] if co == "cur" else s
                start.append([f"`{f.name}`", co, commit, spread(warm, secs), len(warm)])
    return "\n\n".join([
        "Two checkouts run in alternation on the same 2-core CPU (`bash benchmarks/against_base.sh BASE CUR "
        f"suite|startup N`; commands and versions in `{folder.as_posix()}/commands.md`): \"base\" is the code "
        "of the day the start-up and suite-time issue was filed, \"cur\" a later commit. Because the CPU's "
        "speed varies by the hour, only the two checkouts of one file compare.",
        "Test suite (the README's test command of each checkout), pytest's seconds:",
        table(["file", "checkout", "commit", "seconds", "tests"], suite),
        "Start-up of the default training run, seconds of wall time (for \"cur\" without its first, "
        "cold-cache round):",
        table(["file", "checkout", "commit", "seconds", "runs"], start), source(folder)])


def memory(root: Path) -> str:
    f = BENCH / "carry_memory.json"
    d = load(root / f)
    rows = [[k.replace(":", " / "), num(v["bytes_per_learner"]),
             ", ".join(f"`{n}` {num(b)}" for n, b in v["largest"].items())] for k, v in d["rows"].items()]
    return "\n\n".join([f"Bytes of training state (the carry) per learner ({command_of(f, d)}), with its "
                        "largest leaves, with the 202-unit humanoid BF set of the GPU measurements (θ: 606 actions × 202 "
                        "units; the default 300-unit set has 900 × 300). A GPU's memory divided by this bounds the "
                        "learners it holds.",
                        table(["task / method", "bytes per learner", "largest leaves (bytes)"], rows)])


def decisions(root: Path) -> str:
    files = [BENCH / "decision_cost_cpu.json", BENCH / "decision_cost_cpu_dcob.json"]
    rows = []
    for f in files:
        d = load(root / f)
        method = "dcob" if "dcob" in f.name else "wfdcob"
        ms, st = d["ms_per_call"], d["action_steps_at_start"]
        rows.append([method, secs(ms["decide"]), secs(ms["features"]), secs(ms["choice_values"]),
                     secs(ms["choose"]), f"{st['mean']:.1f} ({st['min']}–{st['max']})"])
    ffi = BENCH / "ffi_vs_callback.json"
    fr = [[r["batch"], r["method"], "FFI handler" if r["ffi"] else "`pure_callback`",
           num(r["cpu_us_per_learner_control_step"])] for r in load(root / ffi)["rows"]]
    slots = BENCH / "cpu2_20261220" / "slot_moves.json"
    by = defaultdict(list)
    for r in load(root / slots)["rows"]:
        by[r["variant"]].append(r["us_per_decision"])
    sr = [[v, num(min(x)), num(statistics.median(x))] for v, x in by.items()]
    return "\n\n".join([
        "One learner's decision on the 2-core CPU (`python -m benchmarks.decision_cost --method M --out "
        "FILE`), milliseconds per call of `Trainer.decide` and its parts, and how many control steps an "
        "action lasts at the standing start (jump):",
        table(["method", "decide ms", "features ms", "choice values ms", "choose ms",
               "action length, control steps: mean (min–max)"], rows), source(*files),
        "C MuJoCo through the XLA FFI handler against the `pure_callback` fallback, process CPU time per "
        f"learner and control step ({command_of(ffi, load(root / ffi))}):",
        table(["learners", "method", "path", "CPU µs per learner step"], fr),
        "Moving a deciding learner's parameters and trace in and out of the batch (40 jumping DCOB learners, "
        f"5 slots per pass; {command_of(slots, load(root / slots))}), µs per decision over the rounds: "
        "`gather` is one gather/scatter per array, `unrolled` one row copy per slot (the trainer's way), "
        "`loop` the row copies in a loop; `in_cache` and `read_only` are floors.",
        table(["variant", "min µs", "median µs"], sr)])


def test_tiers(root: Path) -> str:
    """The two test tiers: pytest's closing line and the tests' summed seconds (benchmarks/test_times.py)."""
    rows, files = [], []
    for tier in ("fast", "slow"):
        times, out = root / TESTS / f"{tier}_tier_cpu2.jsonl", root / TESTS / f"{tier}_tier_cpu2.txt"
        if not (times.is_file() and out.is_file()):
            continue
        recs = [json.loads(line) for line in times.read_text().splitlines() if line.strip()]
        closing = next((line for line in out.read_text().splitlines() if " in " in line and "passed" in line), "")
        m = re.search(r"in ([0-9.]+)s", closing)
        rows.append([f"`./run.sh test{' -m slow' if tier == 'slow' else ''}`", closing.split(" in ")[0],
                     secs(float(m.group(1))) if m else "", secs(sum(r["cpu"] + r["child"] for r in recs)),
                     secs(max(r["wall"] for r in recs))])
        files += [times.relative_to(root), out.relative_to(root)]
    if not rows:
        return "No measurement."
    return "\n\n".join([
        "The two tiers on the project's 2-core CPU with nothing else running (`-p no:cacheprovider`, a fresh "
        "compilation cache; `WFJAX_TEST_TIMES=<tier>_tier_cpu2.jsonl python -m pytest -q -n 2 --dist loadgroup "
        "-p benchmarks.test_times [-m slow]`): pytest's closing line, its wall time, the CPU seconds of all "
        "tests (set-up included) and the longest test's wall time.",
        table(["tier", "tests", "wall [s]", "CPU of all tests [s]", "longest test [s]"], rows), source(*files)])


SECTIONS = [
    ("Test tiers", test_tiers),
    ("Navigation, end to end", nav_end_to_end),
    ("Start-up", startup),
    ("Test suite and start-up against older code", suite_against_base),
    ("Several processes", processes),
    ("The humanoid trainer on a 2-core CPU", cpu_trainer),
    ("One CPU device or one per core", cpu_devices_study),
    ("16 CPU cores", cpu16_study),
    ("GPU", gpu_trainer),
    ("The humanoid env alone", humanoid_env),
    ("Memory per learner", memory),
    ("Decisions", decisions),
]

INTRO = """# Engineering numbers

Throughput, start-up and test times of wfjax, rendered by `python -m benchmarks.report` from the
measurement files under `results/bench/` (each holds the command that wrote it and the machine it ran
on). Do not edit this file by hand: change or add a measurement, then run the command again
(`tests/test_report.py` fails while this file differs from its rendering). How to run the benchmarks:
[benchmarks and tests](../docs/benchmarks.md); the results of the paper's experiments:
[README](README.md); how these numbers came about, sitting by sitting: [history](history.md).

Most CPU numbers come from the project's 2-core virtual machine, whose speed changed noticeably between
sittings; compare numbers within one table (often within one file) only.
"""


def render(root: Path = ROOT) -> str:
    parts = [INTRO]
    for title, fn in SECTIONS:
        parts.append(f"## {title}\n\n{fn(root)}\n")
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when the committed report is stale")
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout (default: this one)")
    a = ap.parse_args(argv)
    text, path = render(a.root), a.root / REPORT
    if a.check:
        if not path.exists() or path.read_text() != text:
            print(f"{REPORT} is stale: run python -m benchmarks.report", file=sys.stderr)
            return 1
        return 0
    path.write_text(text)
    print(f"written: {REPORT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
