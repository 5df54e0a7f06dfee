"""Wall time of ``python scripts/train.py [overrides]`` end to end, broken down by phase.

    python -m benchmarks.startup_time [--repeat 3] [--cache warm|cold|off] [--json out.json] [key=value ...]

Each repeat starts a fresh interpreter (a child process) that times, around the functions doing
the work, the phases: interpreter start and exit (python and ``site`` up to the first line of the
child, and from the command's return to the end of the process),
config (compose + validate + build the env/action set/learner), init (the initial carry), compile,
training (the compiled chunks), checkpoint saves, logs (CSVs, summary.json), figures (curve.png,
greedy rollouts and map.png) and imports (everything else: module imports on the way, mostly). The
total is measured from outside. The child writes its run folder into a temporary directory.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
t_first = time.perf_counter()
from collections import defaultdict
spent = defaultdict(float)

def timed(owner, name, phase):
    fn = getattr(owner, name)
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            spent[phase] += time.perf_counter() - t
    setattr(owner, name, wrapper)

argv = json.loads(sys.argv[1])
import contextlib, gc, wfjax.cli.commands as commands
collector = {"n": 0, "s": 0.0, "t": 0.0}
def on_gc(phase, info):
    if phase == "start":
        collector["t"] = time.perf_counter()
    else:
        collector["n"] += 1
        collector["s"] += time.perf_counter() - collector["t"]
gc.callbacks.append(on_gc)
tuned = sys.argv[3] == "command" and hasattr(commands, "process_gc")  # as wfjax-train, or Python's defaults
gc_settings = commands.process_gc(True) if tuned else contextlib.nullcontext()
gc_settings.__enter__()
import wfjax.train.devices as dev
dev.configure_from_argv(argv)
if hasattr(dev, "configure_compile_cache"):  # what wfjax-train / scripts/train.py do
    dev.configure_compile_cache()
t_imp = time.perf_counter()
import wfjax.cli.train as cli, wfjax.cli.run as run, wfjax.io.checkpoint as ck
spent["imports (eager, before config)"] += time.perf_counter() - t_imp
timed(cli, "configure", "config")
timed(run.Run, "init", "init")
timed(run.Run, "compile", "compile")
timed(run.Run, "write_logs", "logs + curve.png")
timed(run.Run, "nav_figure", "greedy rollouts + map.png")
_save = ck.Checkpoints.save
def save(self, step, carry, meta):
    t = time.perf_counter()
    try:
        return _save(self, step, carry, meta)
    finally:
        spent["checkpoint"] += time.perf_counter() - t
        if meta.get("reason") == "periodic":  # inside the summary's train_wall_s
            spent["periodic checkpoints (in training)"] += time.perf_counter() - t
ck.Checkpoints.save = save
timed(ck.Checkpoints, "__init__", "checkpoint")
programs = {"programs": dev.program_cache_dir()} if hasattr(dev, "program_cache_dir") else {}  # as wfjax-train
rc = cli.train_main(argv, **programs)
gc_settings.__exit__(None, None, None)
total_in = time.perf_counter() - t_first
summary = json.loads(open(sys.argv[2]).read())
spent["training (chunks)"] = summary["train_wall_s"] - spent.pop("periodic checkpoints (in training)", 0.0)
print("PHASES " + json.dumps({"rc": rc, "in_child": total_in, "phases": dict(spent),
                              "gc": {"collections": collector["n"], "seconds": collector["s"],
                                     "objects frozen at return": gc.get_freeze_count()}}))
"""


def once(overrides: list[str], cache: str, collector: str = "command") -> dict:
    """One fresh-interpreter run: {"total", "interpreter start + exit", phase: seconds, "imports and
    other", and, not part of the total, "gc ..." (the cyclic collector's collections and seconds
    inside the phases, the objects frozen when the command returned)}. ``cache``: the persistent
    compilation cache folder ("" = off); ``collector``: "command" (the training command's settings,
    :func:`wfjax.cli.commands.process_gc`) or "default" (Python's)."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [*overrides, f"out={tmp}", "name=startup", "progress=false"]
        env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache)
        t = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", CHILD, json.dumps(argv), f"{tmp}/startup/summary.json", collector],
                           capture_output=True, text=True, cwd=REPO, env=env)
        total = time.perf_counter() - t
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("PHASES ")), None)
    if p.returncode != 0 or line is None:
        raise SystemExit(f"child failed (exit {p.returncode}):\n{p.stdout}\n{p.stderr}")
    got = json.loads(line[len("PHASES "):])
    phases = got["phases"]
    # the summary's training time is inside train_main: the rest of train_main is imports and glue
    out = {"total": total, "interpreter start + exit": total - got["in_child"], **phases}
    out["imports and other"] = total - sum(v for k, v in out.items() if k != "total")
    return {**out, **{f"gc {k}": v for k, v in got["gc"].items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--cache", choices=["cold", "warm", "off"], default="warm",
                    help="persistent compilation cache and exported programs: empty before every run (cold), "
                         "filled by an untimed first run (warm, a second `python scripts/train.py`), or off")
    ap.add_argument("--gc", choices=["command", "default"], default="command",
                    help="the cyclic collector's settings: the training command's (default) or Python's")
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_intermixed_args()
    with tempfile.TemporaryDirectory() as cache_root:  # the exported programs go beside, <cache>-programs
        warm = os.path.join(cache_root, "xla")
        if a.cache == "warm":
            once(a.overrides, warm, a.gc)
        runs = [once(a.overrides, "" if a.cache == "off" else
                     warm if a.cache == "warm" else os.path.join(tempfile.mkdtemp(dir=cache_root), "xla"), a.gc)
                for _ in range(a.repeat)]
    keys = list(runs[0])
    med = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in keys}
    for k in keys:
        unit = "" if k.startswith("gc ") and "seconds" not in k else " s"
        print(f"{k:>34}: {med[k]:6.2f}{unit}  (" + ", ".join(f"{r.get(k, 0.0):.2f}" for r in runs) + ")")
    if a.json:
        a.json.write_text(json.dumps({"overrides": a.overrides, "cache": a.cache, "gc": a.gc, "median": med, "runs": runs},
                                     indent=1))


if __name__ == "__main__":
    main()
