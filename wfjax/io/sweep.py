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


def write_outputs(run_dir, settings, seeds: int, returns, lengths, outcomes, write, keep=None) -> list[dict]:
    """Per-setting summaries (learners setting-major: learner = setting·seeds + seed), a table
    ranked by converged return, and the mean curves of the best settings. ``keep`` (bool per
    learner; default all) leaves out learners that diverged (``on_nonfinite``): a setting without
    any learner left has no statistics and ranks last. ``write(path, text)`` writes atomically."""
    keep = np.ones(returns.shape[0], bool) if keep is None else np.asarray(keep, bool)
    rows = []
    for i, st in enumerate(settings):
        sl = np.arange(i * seeds, (i + 1) * seeds)
        sl = sl[keep[sl]]
        row = {"setting": st, "label": label(st), "diverged": int(seeds - len(sl))}
        if len(sl):
            s = metrics.summarize(returns[sl], lengths[sl], outcomes[sl])
            row.update({"final_mean_return": s["final_mean_return"],
                        "final_return_std_over_seeds": float(np.std(s["final_return_per_learner"])),
                        "fraction_learners_ever_success": s["fraction_learners_ever_success"],
                        "episodes_until_all_reached_goal_once": s["episodes_until_all_reached_goal_once"],
                        "auc_mean_return": float(returns[sl].mean())})
        else:
            row.update({k: None for k in ("final_mean_return", "final_return_std_over_seeds",
                                          "fraction_learners_ever_success", "episodes_until_all_reached_goal_once",
                                          "auc_mean_return")})
        rows.append(row)
    ranked = sorted(range(len(rows)), key=lambda i: (rows[i]["final_mean_return"] is None,
                                                     -(rows[i]["final_mean_return"] or 0.0)))
    for rank, i in enumerate(ranked, 1):
        rows[i]["rank"] = rank
    write(run_dir / "sweep.json", json.dumps({"seeds_per_setting": seeds, "settings": rows}, indent=1))
    lines = ["| rank | setting | final mean return | std over seeds | seeds ever at goal | mean return (all episodes) |",
             "|---|---|---|---|---|---|"]
    for i in ranked:
        r = rows[i]
        if r["final_mean_return"] is None:
            lines.append(f"| {r['rank']} | {r['label']} | every seed diverged | | | |")
            continue
        lines.append(f"| {r['rank']} | {r['label']} | {r['final_mean_return']:.4f} | "
                     f"{r['final_return_std_over_seeds']:.4f} | {r['fraction_learners_ever_success']:.2f} | "
                     f"{r['auc_mean_return']:.4f} |")
    write(run_dir / "sweep.md", "\n".join(lines) + "\n")
    best = {rows[i]["label"]: returns[i * seeds:(i + 1) * seeds][keep[i * seeds:(i + 1) * seeds]].mean(0)
            for i in ranked[:5] if rows[i]["final_mean_return"] is not None}
    plotting.overlay(best, run_dir / "sweep_best.png", "best settings (mean over seeds)")
    return rows
