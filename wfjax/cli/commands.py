"""The console commands (``wfjax-train``, ``wfjax-evaluate``, ``wfjax-plot``, ``wfjax-make-basis``
in ``pyproject.toml``); ``scripts/*.py`` are thin wrappers around them (``scripts/bench.py`` wraps
``benchmarks.bench`` of the checkout instead: the benchmarks are not installed).

Nothing heavy is imported here: each command first applies the process-level settings that must
precede JAX (the CPU device count of :func:`wfjax.train.devices.configure_from_argv`; for training
and evaluation, the persistent compilation cache of
:func:`wfjax.train.devices.configure_compile_cache`), then imports what it needs.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import sys

PLOT_DOC = """Overlay learning curves of run folders (Fig. 3 / Fig. 5 style).

    wfjax-plot --out results/nav/fig3.png --title "navigation" \\
        runs/nav-dcob:DCOB runs/nav-wfdcob:WF-DCOB runs/nav-wf10:WF-10
"""

MAKE_BASIS_DOC = """Generate the humanoid basis-function sets (paper §VI-A) into wfjax/data/ with a JSON record of
the command, seed and statistics next to each file.

    wfjax-make-basis em --units 202 --seed 0 --dims full   # EM on random DCOB-style motions
    wfjax-make-basis em --units 202 --seed 0          # the same on the joint angles only
    wfjax-make-basis grid --units 300                  # deterministic space-filling set
"""


# Python's cyclic garbage collector in a training or evaluation process: importing JAX and tracing the
# trainer leave a few 1e5 long-lived objects, which the default thresholds (700, 10, 10) scan hundreds
# of times in a default navigation run and the interpreter's exit scans again. A higher first
# threshold collects a few dozen times; freezing the heap when the command returns lets the exit skip
# it (results/engineering.md, `python -m benchmarks.startup_time --gc default|command`). Results do not
# depend on either.
GC_THRESHOLDS = (10_000, 10, 10)


@contextlib.contextmanager
def process_gc(own_process: bool):
    """The collector settings of :data:`GC_THRESHOLDS` around a command that is its process's own
    (``wfjax-train``, ``python scripts/train.py``: no ``argv`` given); the heap is frozen
    (``gc.freeze``) when it returns. A command called with an ``argv`` (from Python) leaves the
    collector alone."""
    if not own_process:
        yield
        return
    gc.set_threshold(*GC_THRESHOLDS)
    try:
        yield
    finally:
        gc.freeze()


def _argv(argv: list[str] | None) -> list[str]:
    return sys.argv[1:] if argv is None else list(argv)


def _help(argv: list[str], command: str) -> int | None:
    """``-h``/``--help`` (every option with its default or, with overrides such as ``task=jump
    method=wfdcob``, the value it resolves to, and its meaning) and ``--cfg`` / ``--cfg job`` (the
    resolved config) of a key=value command (:mod:`wfjax.cli.options`; no JAX): the exit code, or
    None for neither."""
    flags = [a for a in argv if a.startswith("-")]
    if not flags:
        return None
    rest = [a for a in argv if not a.startswith("-") and a not in ("job", "all")]
    from ..core.schema import ConfigError
    from . import options

    try:
        if any(a in ("-h", "--help") for a in flags):
            print(options.help_text(command, rest))
        elif any(a in ("--cfg", "--cfg=job", "-c") for a in flags):
            print(options.cfg_text(command, rest))
        else:
            print(f"error: unknown flag {flags[0]!r}; use --help, --cfg or key=value overrides", file=sys.stderr)
            return 2
    except Exception as e:  # noqa: BLE001 - a bad override: hydra's or the schema's error, in one line
        text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"error: {text}", file=sys.stderr)
        return 2
    return 0


def train(argv: list[str] | None = None) -> int:
    """``wfjax-train key=value ...``: exit code 0, 2 (bad input), 3 (non-finite stop) or 130 (Ctrl-C)."""
    own, argv = argv is None, _argv(argv)
    if (code := _help(argv, "train")) is not None:
        return code
    with process_gc(own):
        from ..train.devices import (configure_compile_cache, configure_from_argv, distributed_from_argv,
                                     join_processes, program_cache_dir)

        dist = distributed_from_argv(argv)
        configure_from_argv(argv, processes=dist.processes or 1)  # the CPU device count must reach XLA before JAX starts
        configure_compile_cache()
        join_processes(dist)  # several processes: joined before JAX's backend starts
        from ..io.safety import quiet_broken_pipe
        from .train import train_main

        return quiet_broken_pipe(lambda: train_main(argv, programs=program_cache_dir()))


def evaluate(argv: list[str] | None = None) -> int:
    """``wfjax-evaluate run=<run dir> ...``: a per-seed table and ``evaluation.json``."""
    own, argv = argv is None, _argv(argv)
    if (code := _help(argv, "evaluate")) is not None:
        return code
    with process_gc(own):
        from ..train.devices import configure_compile_cache, configure_from_argv

        configure_from_argv(argv, default=None, run_key="run")  # the run's device count (its padded batch)
        configure_compile_cache()
        from ..io.safety import quiet_broken_pipe
        from .evaluate import main

        return quiet_broken_pipe(lambda: main(argv))


def plot(argv: list[str] | None = None) -> int:
    """``wfjax-plot --out fig.png RUN[:LABEL] ...``: overlaid learning curves (exit 2 on missing runs)."""
    ap = argparse.ArgumentParser(prog="wfjax-plot", description=PLOT_DOC,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="RUN_DIR[:LABEL] (label defaults to the method name)")
    ap.add_argument("--out", required=True, help="output PNG")
    ap.add_argument("--title", default="")
    ap.add_argument("--zoom-from", type=float, default=0.5, help="fraction of the run where the zoom starts; <0: no zoom")
    ap.add_argument("--linear-x", action="store_true", help="linear episode axis (default: log)")
    ap.add_argument("--ci", action="store_true", help="95%% confidence band of the mean over learners")
    ap.add_argument("--smooth", type=int, default=1, help="average each learner's returns over N episodes first")
    a = ap.parse_args(_argv(argv))
    from ..io.reporting import overlay_runs

    bad = (f"--zoom-from must be a fraction below 1 (negative: no zoom), got {a.zoom_from}" if not a.zoom_from < 1
           else f"--smooth must be >= 1 (episodes), got {a.smooth}" if a.smooth < 1 else None)
    if bad:
        print(f"error: {bad}", file=sys.stderr)
        return 2
    try:
        warnings = overlay_runs(a.runs, a.out, a.title, None if a.zoom_from < 0 else a.zoom_from, not a.linear_x,
                                ci=a.ci, smooth=a.smooth)
    except (OSError, ValueError) as e:  # missing runs, unwritable --out
        print(f"error: {e}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    from pathlib import Path

    print(f"wrote {Path(a.out).resolve()}")
    return 0


def make_basis(argv: list[str] | None = None) -> int:
    """``wfjax-make-basis em|grid|bubble ...``: a basis-function set and its JSON record."""
    argv = _argv(argv)
    ap = argparse.ArgumentParser(prog="wfjax-make-basis", description=MAKE_BASIS_DOC,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kind", choices=["em", "grid", "bubble"])
    ap.add_argument("--units", type=int, default=202)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--task", default="crawl", choices=["crawl", "jump"], help="env used to collect states (em)")
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--steps", type=int, default=4000, help="control steps per robot (em)")
    ap.add_argument("--iters", type=int, default=100, help="EM iterations")
    ap.add_argument("--dims", default="joints", choices=["joints", "pose", "full"],
                    help="state dimensions the EM units cover: the 5 joint angles, + torso height and "
                         "orientation, or the full 21-D state (see benchmarks/bf_dimension_study.py)")
    ap.add_argument("--out", default=None, help="output .dat (default wfjax/data/humanoid_<kind><units>[_<dims>].dat)")
    a = ap.parse_args(argv)
    from .make_basis import main

    return main(a, ["make_basis.py", *argv])  # the record names the scripts/ command
