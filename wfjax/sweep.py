"""Hyper-parameter sweeps: a grid of learner settings × seeds as one batch (vmapped, one compiled
loop), and the per-setting outputs (summary, ranked table, best curves)."""

from __future__ import annotations

import itertools
import json

import numpy as np

from . import metrics, plotting


def grid(sweep: dict[str, list[float]]) -> list[dict[str, float]]:
    """All combinations of the swept values, in row-major order of the keys given ([{}] if none)."""
    keys = list(sweep)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(sweep[k] for k in keys))]


def label(setting: dict[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in setting.items()) or "default"


def write_outputs(run_dir, settings, seeds: int, returns, lengths, outcomes, write) -> list[dict]:
    """Per-setting summaries (learners setting-major: learner = setting·seeds + seed), a table
    ranked by converged return, and the mean curves of the best settings.
    ``write(path, text)`` writes atomically."""
    rows = []
    for i, st in enumerate(settings):
        sl = slice(i * seeds, (i + 1) * seeds)
        s = metrics.summarize(returns[sl], lengths[sl], outcomes[sl])
        rows.append({"setting": st, "label": label(st), "final_mean_return": s["final_mean_return"],
                     "final_return_std_over_seeds": float(np.std(s["final_return_per_learner"])),
                     "fraction_learners_ever_success": s["fraction_learners_ever_success"],
                     "episodes_until_all_reached_goal_once": s["episodes_until_all_reached_goal_once"],
                     "auc_mean_return": float(returns[sl].mean())})
    ranked = sorted(range(len(rows)), key=lambda i: -rows[i]["final_mean_return"])
    for rank, i in enumerate(ranked, 1):
        rows[i]["rank"] = rank
    write(run_dir / "sweep.json", json.dumps({"seeds_per_setting": seeds, "settings": rows}, indent=1))
    lines = ["| rank | setting | final mean return | std over seeds | seeds ever at goal | mean return (all episodes) |",
             "|---|---|---|---|---|---|"]
    for i in ranked:
        r = rows[i]
        lines.append(f"| {r['rank']} | {r['label']} | {r['final_mean_return']:.4f} | "
                     f"{r['final_return_std_over_seeds']:.4f} | {r['fraction_learners_ever_success']:.2f} | "
                     f"{r['auc_mean_return']:.4f} |")
    write(run_dir / "sweep.md", "\n".join(lines) + "\n")
    best = {rows[i]["label"]: returns[i * seeds:(i + 1) * seeds].mean(0) for i in ranked[:5]}
    plotting.overlay(best, run_dir / "sweep_best.png", "best settings (mean over seeds)")
    return rows
