"""Is the comparison fair to each method's exploration schedule? Each method's sweep over its
schedule (one run folder per method, a grid of settings × seeds trained as one batch, e.g.
``results/schedule_sweep/run_nav.sh``) is reduced to its best setting (the highest final mean
return: the last 10 % of the episodes, mean over the setting's seeds) and the methods are compared
at their best settings and at one shared setting, with Welch's 95 % intervals.

    python -m benchmarks.schedule_fairness ROOT dcob:DCOB wfdcob:WF-DCOB [--shared tau0=0.03,tau_decay=0.001]
        [--figure ROOT/best.png] > ROOT/fairness.md

The best setting is chosen on the same seeds it is reported on, so its return is biased upwards
(more so the more settings a method has); the shared setting has no such bias.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from wfjax.io import plotting
from wfjax.io.reporting import final_window, load_run, mean_ci, smooth_returns, welch


def settings_of(run_dir: Path, keys: list[str]) -> list[tuple]:
    """Each learner's setting as a tuple of the ``keys`` values (learners.csv)."""
    with open(run_dir / "learners.csv") as f:
        return [tuple(float(row[k]) for k in keys) for row in csv.DictReader(f)]


def per_setting(run_dir: Path) -> tuple[list[str], dict[tuple, np.ndarray], np.ndarray]:
    """(the swept keys, setting -> each seed's final return, returns (learners, episodes))."""
    run = load_run(run_dir)
    keys = sorted((run["config"].get("sweep") or {}).keys())
    returns = np.asarray(run["returns"], np.float64)
    finals = final_window(returns, returns.shape[1])
    groups: dict[tuple, list[int]] = {}
    for s, key in enumerate(settings_of(run_dir, keys)):
        groups.setdefault(key, []).append(s)
    return keys, {k: np.asarray(v) for k, v in groups.items()}, returns


def label(keys, setting) -> str:
    return " ".join(f"{k}={v:g}" for k, v in zip(keys, setting))


def verdict(lo: float, hi: float) -> str:
    return "higher" if lo > 0 else "lower" if hi < 0 else "not distinguishable"


def fmt(m, lo, hi) -> str:
    return f"{m:.4f} [{lo:.4f}, {hi:.4f}]"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("specs", nargs="+", help="NAME:LABEL, a run folder under ROOT and its label")
    ap.add_argument("--shared", default=None, help="a setting every sweep holds, e.g. tau0=0.03,tau_decay=0.001")
    ap.add_argument("--figure", type=Path, default=None, help="the best settings' curves")
    a = ap.parse_args(argv)
    rows, best = [], {}
    for spec in a.specs:
        name, _, lab = spec.partition(":")
        keys, groups, returns = per_setting(a.root / name)
        finals = final_window(returns, returns.shape[1])
        top = max(groups, key=lambda k: finals[groups[k]].mean())
        shared = None
        if a.shared:
            want = dict(kv.split("=") for kv in a.shared.split(","))
            shared = next((k for k in groups if all(abs(v - float(want[n])) < 1e-12 for n, v in zip(keys, k)
                                                    if n in want)), None)
        best[lab] = {"finals": finals[groups[top]], "curve": returns[groups[top]], "auc": returns[groups[top]].mean(1),
                     "shared": None if shared is None else finals[groups[shared]]}
        rows.append(f"| {lab} | {len(groups)} × {len(groups[top])} seeds | {label(keys, top)} | "
                    f"{fmt(*mean_ci(finals[groups[top]]))} | {fmt(*mean_ci(returns[groups[top]].mean(1)))} | "
                    f"{'—' if shared is None else fmt(*mean_ci(finals[groups[shared]]))} |")
    out = ["Final return: each seed's mean return over the last 10 % of the episodes; mean over the "
           "setting's seeds [95 % Student-t interval].", "",
           f"| method | settings × seeds | best setting | its final return | its mean return over all episodes | "
           f"final return at the shared setting ({a.shared or 'none'}) |", "|---|---|---|---|---|---|", *rows, "",
           "Differences (row − column method), 95 % Welch interval:", "",
           "| comparison | final, at each method's best setting | verdict | all episodes, at the best settings | "
           "verdict | final, at the shared setting | verdict |",
           "|---|---|---|---|---|---|---|"]
    labs = list(best)
    for i, la in enumerate(labs):
        for lb in labs[i + 1:]:
            d = welch(best[la]["finals"], best[lb]["finals"])
            u = welch(best[la]["auc"], best[lb]["auc"])
            cells = [fmt(*d), verdict(d[1], d[2]), fmt(*u), verdict(u[1], u[2])]
            if best[la]["shared"] is not None and best[lb]["shared"] is not None:
                s = welch(best[la]["shared"], best[lb]["shared"])
                cells += [fmt(*s), verdict(s[1], s[2])]
            else:
                cells += ["—", "—"]
            out.append(f"| {la} − {lb} | " + " | ".join(cells) + " |")
    print("\n".join(out))
    if a.figure:
        plt = plotting.pyplot()
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for lab, b in best.items():
            sm = smooth_returns(b["curve"], 20)
            stats = np.array([mean_ci(sm[:, e]) for e in range(sm.shape[1])])
            x = np.arange(1, sm.shape[1] + 1)
            ax.plot(x, stats[:, 0], label=f"{lab} (best schedule)")
            ax.fill_between(x, stats[:, 1], stats[:, 2], alpha=0.25)
        ax.set(xscale="log", xlabel="episode", ylabel="return (20-episode mean)",
               title="each method at its best exploration schedule (mean, 95 % CI)")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.figure, dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main()
