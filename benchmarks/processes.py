"""What training in several processes costs against one process on as many CPU devices: the same run
(``scripts/train.py`` with the given overrides) once as one process with ``cpu_devices=N`` and once
as N processes of one CPU device each, joined over localhost (``distributed.*``), unpinned and
each pinned to its own share of the cores (``sched_setaffinity``, as ``taskset -c`` does),
alternating for ``--repeat`` rounds; each row holds the summary's timings and whether the logs are
bit-identical to the one process's.

    python -m benchmarks.processes --processes 2 --repeat 3 --json results/bench/processes/x.json [key=value ...]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOGS = ("returns.csv", "lengths.csv", "outcomes.csv")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def launch(args: list[str], processes: int = 1, pin: bool = False, env: dict | None = None,
           timeout: float | None = None) -> list[subprocess.CompletedProcess]:
    """``scripts/train.py args`` as ``processes`` processes joined over localhost (``distributed.*``;
    1: one plain process), with ``pin`` each on its own slice of this process's cores (as ``taskset
    -c`` does); their outputs once all have ended (all are killed when one outlasts ``timeout``)."""
    cmd = [sys.executable, str(REPO / "scripts" / "train.py"), *args]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"} if env is None else env
    extra = [[]]
    if processes > 1:
        join = [f"distributed.coordinator=localhost:{_port()}", f"distributed.processes={processes}"]
        extra = [join + [f"distributed.process_id={i}"] for i in range(processes)]
    cores = sorted(os.sched_getaffinity(0))
    share = [cores[i::processes] for i in range(processes)]
    procs = [subprocess.Popen(cmd + e, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              preexec_fn=(lambda c=share[i]: os.sched_setaffinity(0, c)) if pin else None)
             for i, e in enumerate(extra)]
    outs = []
    for p in procs:
        try:
            out, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            raise
        outs.append(subprocess.CompletedProcess(p.args, p.returncode, out, err))
    return outs


def train(args: list[str], processes: int, pin: bool = False) -> float:
    """:func:`launch` that must succeed; returns the wall seconds."""
    t0 = time.perf_counter()
    done = launch(args, processes, pin)
    if any(p.returncode for p in done):
        raise SystemExit(f"training failed: {done[0].stderr[-2000:]}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    n, rows = a.processes, []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeat):
            for kind, procs, devices, pin in (("one process", 1, n, False), (f"{n} processes", n, 1, False),
                                              (f"{n} processes, pinned", n, 1, True)):
                name = f"r{r}-{procs}{'p' if pin else ''}"
                args = [*a.overrides, "progress=false", f"out={tmp}", f"name={name}", f"cpu_devices={devices}"]
                wall = train(args, procs, pin)
                s = json.loads((Path(tmp) / name / "summary.json").read_text())
                rows.append({"round": r, "kind": kind, "wall_s": round(wall, 2), "compile_s": s["compile_s"],
                             "train_wall_s": s["train_wall_s"], "env_steps_per_s": s["env_steps_per_s"],
                             "chunks": s["chunks"]})
                print(rows[-1], flush=True)
            for row, name in ((rows[-2], f"r{r}-{n}"), (rows[-1], f"r{r}-{n}p")):
                row["logs_identical_to_one_process"] = all(
                    (Path(tmp) / f"r{r}-1" / f).read_text() == (Path(tmp) / name / f).read_text() for f in LOGS)
    out = {"command": "python -m benchmarks.processes " + " ".join(sys.argv[1:]), "processes": n, "rows": rows,
           "median_train_wall_s": {k: statistics.median(x["train_wall_s"] for x in rows if x["kind"] == k)
                                   for k in ("one process", f"{n} processes", f"{n} processes, pinned")},
           "machine": {"cpu_count": os.cpu_count(), "when": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}}
    print(json.dumps(out["median_train_wall_s"]))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
