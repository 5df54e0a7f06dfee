"""Where one compiled training chunk spends its device time, attributed to source lines.

Runs the trainer's chunk once under ``jax.profiler`` (perfetto trace), sums the duration of every
device kernel and maps each kernel to its HLO instruction in the compiled module, whose metadata
names the Python source line that produced it. Prints and writes the time per source line (and per
file), so trainer overhead can be read off directly (MJX lines = physics, wfjax lines = learning).

    python -m benchmarks.profile_chunk --task crawl --method wfdcob --batch 4096 --iterations 40 \
        --out results/bench/profile_crawl_wfdcob_4096.json [key=value ...]
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import re
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from benchmarks.bench import NAV_METHODS
from wfjax.cli.train import compose
from wfjax.cli.config import build
from wfjax.train.batch import Batch, machine
from wfjax.io.runfiles import atomic_write

_INSTR = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+) = .*?metadata=\{([^}]*)\}")
_FIELD = re.compile(r'(op_name|source_file|source_line|stack_frame_id)=(?:"([^"]*)"|(\d+))')
_ROW = re.compile(r'^(\d+) (?:"(.*)"|\{(.*)\})$')


def _tables(text: str) -> dict[str, dict[int, object]]:
    """The FileNames / FunctionNames / FileLocations / StackFrames tables of an HLO module's text."""
    tables, cur = {}, None
    for line in text.splitlines():
        if line in ("FileNames", "FunctionNames", "FileLocations", "StackFrames"):
            cur = tables.setdefault(line, {})
            continue
        m = _ROW.match(line) if cur is not None else None
        if not m:
            cur = None
            continue
        cur[int(m.group(1))] = m.group(2) if m.group(2) is not None else dict(
            kv.split("=") for kv in m.group(3).split())
    return tables


def hlo_sources(text: str) -> dict[str, tuple[str, str]]:
    """HLO instruction name (normalised) -> (op_name, "file:line function") of the innermost user
    frame, from a compiled module's text (``source_file``/``source_line`` metadata, or the
    ``stack_frame_id`` tables of newer XLA)."""
    t = _tables(text)
    files, funcs, locs, frames = (t.get(k, {}) for k in ("FileNames", "FunctionNames", "FileLocations",
                                                          "StackFrames"))

    def frame(fid: int) -> str:
        loc = locs.get(int(frames.get(fid, {}).get("file_location_id", -1)), {})
        if not loc:
            return "?:?"
        return (f"{Path(files.get(int(loc['file_name_id']), '?')).name}:{loc['line']} "
                f"{funcs.get(int(loc['function_name_id']), '?')}")

    out = {}
    for line in text.splitlines():
        m = _INSTR.match(line)
        if not m:
            continue
        f = {k: (a or b) for k, a, b in _FIELD.findall(m.group(2))}
        if "stack_frame_id" in f:
            src = frame(int(f["stack_frame_id"]))
        else:
            src = f"{Path(f.get('source_file', '?')).name}:{f.get('source_line', '?')}"
        out[_norm(m.group(1))] = (f.get("op_name", ""), src)
    return out


def _norm(name: str) -> str:
    return re.sub(r"[.\-]", "_", name)


def device_kernels(trace_dir: Path) -> list[tuple[str, float, dict]]:
    """(name, duration µs, args) of every device-side event of the perfetto trace."""
    files = sorted(trace_dir.rglob("*.trace.json.gz")) + sorted(trace_dir.rglob("perfetto_trace.json.gz"))
    if not files:
        raise FileNotFoundError(f"no trace under {trace_dir}")
    ev = json.loads(gzip.open(files[0]).read())
    events = ev["traceEvents"] if isinstance(ev, dict) else ev
    pnames = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    dev_pids = {p for p, n in pnames.items() if "/device:" in n and "CPU" not in n.upper().split("/DEVICE:")[-1]}
    print("trace processes:", sorted(set(pnames.values()))[:12], "device:", sorted(pnames[p] for p in dev_pids))
    if not dev_pids:  # CPU backend: take the XLA thunk events of the host
        dev_pids = set(pnames)
    return [(e["name"], float(e.get("dur", 0.0)), e.get("args", {})) for e in events
            if e.get("ph") == "X" and e.get("pid") in dev_pids]


def attribute(kernels, sources) -> tuple[dict, dict, float]:
    by_line, by_file = collections.Counter(), collections.Counter()
    total = 0.0
    for name, dur, args in kernels:
        op = str(args.get("hlo_op", name))
        # kernels inside a CUDA-graph command buffer name the buffer, not the fusion: use the kernel name
        key = _norm((name if op.startswith("command_buffer") else op).removeprefix("end: "))
        op, src = sources.get(key, sources.get(re.sub(r"_\d+$", "", key), ("?", "?:?")))
        if op == "?" and not key.startswith(("fusion", "loop", "input", "wrapped", "copy", "cublas", "sm")):
            src = f"(other) {name[:40]}"
        by_line[src] += dur
        by_file[src.split(":")[0].removeprefix("(other) ")] += dur
        total += dur
    return dict(by_line), dict(by_file), total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="crawl")
    ap.add_argument("--method", default="wfdcob")
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--dump", type=Path, default=None, help="also write the HLO text and the per-kernel "
                    "totals (gzip) here, to redo the attribution offline")
    ap.add_argument("--from-dump", default=None, metavar="STEM",
                    help="redo the attribution from STEM_hlo.txt.gz and STEM_kernels.json.gz (no run)")
    ap.add_argument("overrides", nargs="*", help="key=value config overrides")
    a = ap.parse_args()
    if a.from_dump:
        sources = hlo_sources(gzip.open(f"{a.from_dump}_hlo.txt.gz").read().decode())
        per = json.loads(gzip.open(f"{a.from_dump}_kernels.json.gz").read())
        kernels = [(name, dur, args or {}) for name, (dur, _, args) in per.items()]
        report(a, *attribute(kernels, sources), extra={"from_dump": a.from_dump})
        return
    ov = [f"task={a.task}"] + NAV_METHODS.get(a.method, [f"method={a.method}"]) + a.overrides
    with tempfile.TemporaryDirectory() as tmp:
        cfg = compose(ov + [f"seeds={a.batch}", "episodes=1000", f"chunk={a.iterations}", f"out={tmp}",
                            "name=p", "progress=false"])
        run = Batch(build(cfg))  # the learners alone: no run folder (tmp holds the trace)
        carry = run.init()
        compiled, compile_s = run.compile(carry)
        sources = hlo_sources(compiled.as_text())
        carry = jax.block_until_ready(compiled(carry))  # warm-up chunk
        s0 = int(np.asarray(carry[0].env_steps).sum())
        tdir = Path(tmp) / "trace"
        t0 = time.perf_counter()
        with jax.profiler.trace(str(tdir), create_perfetto_trace=True):
            carry = jax.block_until_ready(compiled(carry))
        wall = time.perf_counter() - t0
        steps = int(np.asarray(carry[0].env_steps).sum()) - s0
        kernels = device_kernels(tdir)
        by_line, by_file, total = attribute(kernels, sources)
        if a.dump:
            a.dump.mkdir(parents=True, exist_ok=True)
            per = collections.defaultdict(lambda: [0.0, 0, None])
            for name, dur, args in kernels:
                per[name][0] += dur
                per[name][1] += 1
                per[name][2] = per[name][2] or args
            stem = f"{a.task}_{a.method}_{a.batch}"
            (a.dump / f"{stem}_hlo.txt.gz").write_bytes(gzip.compress(compiled.as_text().encode()))
            (a.dump / f"{stem}_kernels.json.gz").write_bytes(gzip.compress(json.dumps(per).encode()))
    print(f"chunk wall {wall:.3f} s (profiled), {steps} learner control steps "
          f"({steps / (a.batch * a.iterations):.3f} per learner-iteration)")
    report(a, by_line, by_file, total, extra={"compile_s": round(compile_s, 2), "chunk_wall_s": round(wall, 4),
                                              "learner_control_steps": steps})


LEARNING = {"trainer.py", "semimdp.py", "schedules.py", "state.py", "learner.py", "wirefit.py", "ngnet.py",
            "action_sets.py", "trajectory.py"}
ENV = {"humanoid.py", "humanoid_model.py", "nav.py"}


def report(a, by_line: dict, by_file: dict, total: float, extra: dict) -> None:
    lines = sorted(by_line.items(), key=lambda kv: -kv[1])
    parts = collections.Counter()
    for f, d in by_file.items():
        parts["learning + loop (wfjax)" if f in LEARNING else "env wrapper (wfjax)" if f in ENV else
              "MJX physics + unattributed"] += d
    print(f"kernel time {total / 1e6:.3f} s: " + ", ".join(f"{k} {100 * v / total:.1f} %" for k, v in parts.items()))
    for f, d in sorted(by_file.items(), key=lambda kv: -kv[1])[:15]:
        print(f"  {100 * d / total:5.1f} %  {f}")
    for src, d in lines[: a.top]:
        print(f"  {100 * d / total:5.1f} %  {d / 1e3:9.2f} ms  {src}")
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(a.out, json.dumps({
            "machine": machine(), "args": {k: str(v) for k, v in vars(a).items()}, **extra,
            "kernel_s": round(total / 1e6, 4), "by_part_ms": {k: round(v / 1e3, 3) for k, v in parts.items()},
            "by_file_ms": {k: round(v / 1e3, 3) for k, v in by_file.items()},
            "by_line_ms": {k: round(v / 1e3, 3) for k, v in lines}}, indent=1))


if __name__ == "__main__":
    main()
