"""Per-learner episode returns of a few short runs (maze and jump, both schedules, a reference
option), to check that a refactor leaves every learner's results bit-identical:

    git checkout OLD && python -m benchmarks.results_fingerprint --out /tmp/old.npz
    git checkout NEW && python -m benchmarks.results_fingerprint --out /tmp/new.npz --compare /tmp/old.npz

``--programs DIR`` compiles through exported programs as the training command does (run it twice
with one DIR to compare the loaded programs too); ``--cases a,b`` runs a subset.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from wfjax.cli.run import Run
from wfjax.cli.train import compose

CASES = {
    "nav_dcob": ["task=nav", "method=dcob", "seeds=6", "episodes=60"],
    "nav_wfdcob": ["task=nav", "method=wfdcob", "seeds=6", "episodes=60", "loop.sync_actions=false"],
    "nav_wf": ["task=nav", "method=wf", "seeds=4", "episodes=30"],
    "jump_wfdcob": ["task=jump", "method=wfdcob", "seeds=3", "episodes=4", "chunk=100"],
    "jump_dcob": ["task=jump", "method=dcob", "seeds=3", "episodes=30", "chunk=200"],
    "jump_wf50": ["task=jump", "method=wf", "method.wires=50", "seeds=3", "episodes=20", "chunk=200"],
    # the per-step schedule with several decision slots per pass (G = ceil(0.125 B) = 5 and 3)
    "nav_wfdcob_async40": ["task=nav", "method=wfdcob", "seeds=40", "episodes=30", "loop.sync_actions=false"],
    "jump_dcob_b20": ["task=jump", "method=dcob", "seeds=20", "episodes=8", "chunk=200"],
    "nav_sbu": ["task=nav", "method=wfdcob", "seeds=4", "episodes=40", "loop.select_before_update=true",
                "loop.sync_actions=false"],
}


def returns_table(returns: np.ndarray) -> np.ndarray:
    """returns.csv as ``np.loadtxt`` reads it: the episode column, then each learner's returns
    printed ``%.6g`` (how earlier fingerprints were taken, from the run folder's file)."""
    values = np.vectorize(lambda v: float("%.6g" % v), otypes=[np.float64])(returns.T)
    return np.column_stack([np.arange(1, values.shape[0] + 1, dtype=np.float64), values])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--compare", type=Path, default=None, help="an earlier --out file")
    ap.add_argument("--programs", type=Path, default=None,
                    help="compile the chunks through this folder of exported programs, as the training command "
                         "does (wfjax/train/programs.py; a second call with the same folder loads them)")
    ap.add_argument("--cases", default=None, help="comma-separated subset of the cases (default: all)")
    a = ap.parse_args()
    cases = CASES if a.cases is None else {k: CASES[k] for k in a.cases.split(",")}
    res = {}
    for name, ov in cases.items():
        run = Run(compose(ov + ["progress=false"]), None)  # no run folder: the logs stay in memory
        if a.programs is not None:
            from wfjax.train.programs import ProgramCache

            run.programs = ProgramCache(a.programs)
        run.train(progress=False)
        res[name] = returns_table(run.episodes.returns)
        print(f"{name:12s} {res[name].shape} mean return {res[name][:, 1:].mean():.6f}", flush=True)
    np.savez(a.out, **res)
    if a.compare:
        old = np.load(a.compare)
        same = {k: bool(k in old.files and np.array_equal(old[k], v)) for k, v in res.items()}
        print("bit-identical:", same)
        sys.exit(0 if all(same.values()) else 1)


if __name__ == "__main__":
    main()
