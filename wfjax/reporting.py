"""Reading run folders back: per-episode tables, summaries and overlays of several runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from . import plotting


def read_table(path) -> np.ndarray:
    """A run's episode × learner CSV as a (learners, episodes) array."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"missing {path}")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 1:].T


def load_run(run_dir) -> dict:
    d = Path(run_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"run folder not found: {d}")
    return {"dir": d, "config": yaml.safe_load((d / "config.yaml").read_text()),
            "summary": json.loads((d / "summary.json").read_text()), "returns": read_table(d / "returns.csv")}


def overlay_runs(specs: list[str], out, title: str = "", zoom_from: float | None = 0.5, log_x: bool = True):
    """Overlay the mean-return curves of ``RUN_DIR[:LABEL]`` specs into ``out``."""
    curves = {}
    for spec in specs:
        path, _, label = spec.partition(":")
        run = load_run(path)
        m = run["config"]["method"]
        label = label or (m["name"] if m["name"] != "wf" else f"WF-{m['wires']}")
        curves[label] = run["returns"].mean(axis=0)
    plotting.overlay(curves, out, title, zoom_from, log_x)
