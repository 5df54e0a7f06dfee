"""Hyper-parameter sweeps: a grid of learner settings × seeds as one batch (vmapped, one compiled
loop), and the per-setting outputs (summary, ranked table with the settings not distinguishable
from the best, per-setting curves)."""

from __future__ import annotations

import itertools
import json

import numpy as np

from . import metrics, plotting
from .reporting import mean_ci, welch

# what the tables' statistics are (printed under the console table, written into sweep.md and sweep.json)
LEGEND = ("final return: each seed's mean return over the final window (the last 10 % of the episodes), "
          "averaged over the setting's seeds, with its 95 % Student-t interval",
          "* the best setting; = not distinguishable from the best (Welch's t-test: the 95 % interval of "
          "the difference from the best includes 0); ? untested (fewer than 2 seeds)")


def grid(sweep: dict[str, list[float]]) -> list[dict[str, float]]:
    """All combinations of the swept values, in row-major order of the keys given ([{}] if none)."""
    keys = list(sweep)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(sweep[k] for k in keys))]


def label(setting: dict[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in setting.items()) or "default"


def _tie(row: dict, best: dict, finals: dict) -> str:
    """'best', 'tie' (the Welch interval of the difference from the best includes 0), 'worse', or
    'untested' (fewer than two seeds on either side)."""
    a, b = finals[row["label"]], finals[best["label"]]
    if row is best:
        return "best"
    if len(a) < 2 or len(b) < 2:
        return "untested"
    _, lo, hi = welch(a, b)
    return "tie" if lo <= 0 <= hi else "worse"


MARK = {"best": "*", "tie": "=", "worse": "", "untested": "?"}


def write_outputs(run_dir, settings, seeds: int, returns, lengths, outcomes, write, keep=None,
                  goal: bool = True) -> list[dict]:
    """Per-setting summaries (learners setting-major: learner = setting·seeds + seed), a table
    ranked by converged return with the settings statistically indistinguishable from the best
    marked (:data:`LEGEND`), ``curve.png`` (every setting's mean curve, the best in colour) and
    ``sweep_best.png`` (the five best). ``keep`` (bool per learner; default all) leaves out
    learners that diverged (``on_nonfinite``): a setting without any learner left has no
    statistics and ranks last. ``goal``: the task has a goal state (else no goal columns).
    ``write(path, text)`` writes atomically."""
    keep = np.ones(returns.shape[0], bool) if keep is None else np.asarray(keep, bool)
    rows, finals, curves = [], {}, {}
    for i, st in enumerate(settings):
        sl = np.arange(i * seeds, (i + 1) * seeds)
        sl = sl[keep[sl]]
        row = {"setting": st, "label": label(st), "diverged": int(seeds - len(sl))}
        if len(sl):
            s = metrics.summarize(returns[sl], lengths[sl], outcomes[sl], goal=goal)
            f = np.asarray(s["final_return_per_learner"], np.float64)
            mean, lo, hi = mean_ci(f)
            row.update({"final_mean_return": s["final_mean_return"],
                        "final_return_ci95": [lo, hi] if len(f) > 1 else None,
                        "final_return_std_over_seeds": float(np.std(f)),
                        "seeds": int(len(sl)), "auc_mean_return": float(returns[sl].mean())})
            if goal:
                row.update({"fraction_learners_ever_success": s["fraction_learners_ever_success"],
                            "episodes_until_all_reached_goal_once": s["episodes_until_all_reached_goal_once"]})
            finals[row["label"]] = f
            curves[row["label"]] = returns[sl].mean(0)
        else:
            row.update({k: None for k in ("final_mean_return", "final_return_ci95", "final_return_std_over_seeds",
                                          "auc_mean_return")}, seeds=0)
            if goal:
                row.update(fraction_learners_ever_success=None, episodes_until_all_reached_goal_once=None)
        rows.append(row)
    ranked = sorted(range(len(rows)), key=lambda i: (rows[i]["final_mean_return"] is None,
                                                     -(rows[i]["final_mean_return"] or 0.0)))
    best = rows[ranked[0]]
    for rank, i in enumerate(ranked, 1):
        r = rows[i]
        r["rank"] = rank
        r["vs_best"] = None if r["final_mean_return"] is None or best["final_mean_return"] is None \
            else _tie(r, best, finals)
        if r["vs_best"] in ("tie", "worse"):
            d, lo, hi = welch(finals[r["label"]], finals[best["label"]])
            r["difference_from_best_welch95"] = [d, lo, hi]
    write(run_dir / "sweep.json", json.dumps({"seeds_per_setting": seeds, "legend": list(LEGEND), "settings": rows},
                                             indent=1))
    write(run_dir / "sweep.md", markdown(rows, ranked, goal))
    labels = [rows[i]["label"] for i in ranked if rows[i]["final_mean_return"] is not None]
    n_kept = int(keep.sum())
    if labels:
        plotting.setting_curves({k: curves[k] for k in labels}, labels[0], run_dir / "curve.png",
                                f"{len(labels)} settings × {seeds} seeds ({n_kept} learners): mean over seeds")
        plotting.overlay({k: curves[k] for k in labels[:5]}, run_dir / "sweep_best.png",
                         "best settings (mean over seeds)", zoom_from=None)
    return rows


def _ci(r: dict) -> str:
    ci = r["final_return_ci95"]
    return f"{r['final_mean_return']:.4f} [{ci[0]:.4f}, {ci[1]:.4f}]" if ci else f"{r['final_mean_return']:.4f}"


def markdown(rows: list[dict], ranked: list[int], goal: bool = True) -> str:
    """sweep.md: the ranked table (best first) and :data:`LEGEND`."""
    head = "| rank | setting | final return, mean [95 % CI] | difference from the best [95 % Welch CI] | vs best |"
    head += " seeds ever at goal |" if goal else ""
    head += " mean return (all episodes) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for i in ranked:
        r = rows[i]
        if r["final_mean_return"] is None:
            lines.append(f"| {r['rank']} | {r['label']} | every seed diverged | | |" + (" |" if goal else "") + " |")
            continue
        diff = r.get("difference_from_best_welch95")
        diff = f"{diff[0]:+.4f} [{diff[1]:+.4f}, {diff[2]:+.4f}]" if diff else "—"
        vs = {"best": "best", "tie": "= (not distinguishable)", "worse": "lower",
              "untested": "? (fewer than 2 seeds)"}[r["vs_best"]]
        line = f"| {r['rank']} | {r['label']} | {_ci(r)} | {diff} | {vs} |"
        if goal:
            line += f" {r['fraction_learners_ever_success']:.2f} |"
        lines.append(line + f" {r['auc_mean_return']:.4f} |")
    return "\n".join(lines) + "\n\n" + "".join(f"- {line}.\n" for line in LEGEND)


def console_table(rows: list[dict]) -> str:
    """One line per setting, best first, for the training command's output (with :data:`LEGEND`)."""
    ranked = sorted(rows, key=lambda r: r["rank"])
    width = max(len(r["label"]) for r in ranked)
    out = [f"{'':2}{'rank':>4}  {'setting':<{width}}  final return, mean [95 % CI]   seeds"]
    for r in ranked:
        if r["final_mean_return"] is None:
            out.append(f"{'':2}{r['rank']:>4}  {r['label']:<{width}}  every seed diverged")
            continue
        out.append(f"{MARK[r['vs_best']]:>2}{r['rank']:>4}  {r['label']:<{width}}  {_ci(r):<30}  {r['seeds']:>5}")
    return "\n".join(out + [f"  {line}" for line in LEGEND])


def path_groups(run_dir, paths: list, seeds: int) -> list[tuple[str, list]] | None:
    """A sweep's per-learner ``paths`` grouped by setting, best first (the ranking of the run's
    sweep.json, which :func:`write_outputs` wrote): (label, the setting's paths); None without
    sweep.json."""
    try:
        rows = json.loads((run_dir / "sweep.json").read_text())["settings"]
    except (OSError, ValueError, KeyError):
        return None
    order = sorted(range(len(rows)), key=lambda i: rows[i]["rank"])
    return [(rows[i]["label"], paths[i * seeds:(i + 1) * seeds]) for i in order]


def print_table(run_dir) -> None:
    """Print the run's sweep.json as :func:`console_table` (nothing without one)."""
    try:
        rows = json.loads((run_dir / "sweep.json").read_text())["settings"]
    except (OSError, ValueError, KeyError):
        return
    print(f"per setting (best first; the table is also in {run_dir / 'sweep.md'}):")
    print(console_table(rows))
