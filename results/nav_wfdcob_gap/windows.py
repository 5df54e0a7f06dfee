"""Fraction of successful episodes (outcome = goal) per episode window, pooled over the seeds of
each run folder, with the standard error over seeds: ``python results/nav_wfdcob_gap/windows.py
RUN_DIR[+RUN_DIR...][:LABEL] ...`` prints one markdown row per spec (episodes 1-50, 51-100,
101-200); run folders joined by ``+`` (e.g. the same setting with other ``seed=``) are pooled."""

import sys
from pathlib import Path

import numpy as np

from wfjax.envs.base import OUTCOME_SUCCESS
from wfjax.reporting import read_table

WINDOWS = ((1, 50), (51, 100), (101, 200))


def fractions(run_dirs: list[str]) -> list[tuple[float, float]]:
    """(success fraction, its standard error over the seeds) of every window, the learners of all
    ``run_dirs`` pooled."""
    out = np.concatenate([read_table(Path(d) / "outcomes.csv") for d in run_dirs]) == OUTCOME_SUCCESS
    res = []
    for a, b in WINDOWS:
        per_seed = out[:, a - 1:b].mean(axis=1)
        res.append((float(per_seed.mean()), float(per_seed.std(ddof=1) / np.sqrt(len(per_seed)))))
    return res


if __name__ == "__main__":
    for spec in sys.argv[1:]:
        path, _, label = spec.partition(":")
        dirs = path.split("+")
        n = sum(read_table(Path(d) / "outcomes.csv").shape[0] for d in dirs)
        cells = " | ".join(f"{m:.3f} ± {s:.3f}" for m, s in fractions(dirs))
        print(f"| {label or Path(dirs[0]).name} | {n} | {cells} |")
