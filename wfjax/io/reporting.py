"""Reading run folders back: per-episode tables, summaries and overlays of several runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from . import plotting


def read_table(path) -> np.ndarray:
    """A run's episode × learner CSV as a (learners, episodes) array; the empty cells of a ragged
    table (learners that stopped early after a non-finite update) read as NaN."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"missing {path}")
    data = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2, filling_values=np.nan)
    return data[:, 1:].T


def load_run(run_dir) -> dict:
    d = Path(run_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"run folder not found: {d}")
    return {"dir": d, "config": yaml.safe_load((d / "config.yaml").read_text()),
            "summary": json.loads((d / "summary.json").read_text()), "returns": read_table(d / "returns.csv")}


# two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (normal beyond)
T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def smooth_returns(returns: np.ndarray, window: int) -> np.ndarray:
    """Each learner's returns (learners, episodes) averaged over a trailing window of ``window``
    episodes (the first ones over what exists); window 1: unchanged."""
    if window <= 1:
        return np.asarray(returns, np.float64)
    r = np.asarray(returns, np.float64)
    c = np.cumsum(r, axis=1)
    out = c.copy()
    out[:, window:] = c[:, window:] - c[:, :-window]
    n = np.minimum(np.arange(1, r.shape[1] + 1), window)
    return out / n


def ci_band(returns: np.ndarray, window: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, low, high) per episode: the mean over learners and its 95 % confidence interval
    (Student's t, n − 1 degrees of freedom), after :func:`smooth_returns`."""
    r = smooth_returns(returns, window)
    n = r.shape[0]
    mean = r.mean(axis=0)
    if n < 2:
        return mean, mean, mean
    half = (T975[n - 2] if n - 1 <= len(T975) else 1.96) * r.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def mismatches(runs: dict[str, dict]) -> list[str]:
    """What makes the curves of ``runs`` (label → :func:`load_run`) unlike each other: different
    episode counts, tasks or learner counts, and sweeps (whose one curve pools their settings)."""
    def differ(what: str, value) -> list[str]:
        vals = {k: value(r) for k, r in runs.items()}
        if len(set(vals.values())) < 2:
            return []
        return [f"the runs differ in {what}: " + ", ".join(f"{k} {v}" for k, v in vals.items())]

    out = differ("episodes", lambda r: r["returns"].shape[1])
    out += differ("task", lambda r: (r["config"].get("task") or {}).get("name"))
    out += differ("learners", lambda r: r["returns"].shape[0])
    for k, r in runs.items():
        sweep = {key: v for key, v in (r["config"].get("sweep") or {}).items() if v}
        if sweep:
            n = int(np.prod([len(v) for v in sweep.values()]))
            out.append(f"{k} is a sweep of {n} settings ({', '.join(sweep)}): its curve is the mean over all of them "
                       f"(its curve.png and sweep.md show each setting)")
    return out


def overlay_runs(specs: list[str], out, title: str = "", zoom_from: float | None = 0.5, log_x: bool = True,
                 ci: bool = False, smooth: int = 1) -> list[str]:
    """Overlay the mean-return curves of ``RUN_DIR[:LABEL]`` specs into ``out``; with ``ci`` each curve
    gets its 95 % confidence band over learners, curves averaged over ``smooth`` episodes first.
    Returns the warnings of :func:`mismatches`."""
    curves, bands, runs = {}, {}, {}
    for spec in specs:
        path, _, label = spec.partition(":")
        run = load_run(path)
        m = run["config"]["method"]
        label = label or (m["name"] if m["name"] != "wf" else f"WF-{m['wires']}")
        runs[label] = run
        r = run["returns"]
        if ci or smooth > 1:
            curves[label], lo, hi = ci_band(r[:, ~np.isnan(r).any(axis=0)], smooth)
            bands[label] = (lo, hi)
        else:
            curves[label] = np.nanmean(r, axis=0) if np.isnan(r).any() else r.mean(axis=0)
    plotting.overlay(curves, out, title, zoom_from, log_x, bands=bands if ci else None)
    return mismatches(runs)


def table(root, specs: list[str]) -> str:
    """Markdown table of run summaries under ``root``: ``RUN[:LABEL]`` per row."""
    lines = ["| method | episodes until every seed reached the goal once | first episode all seeds reach the goal | "
             "converged return (mean of last 10%) | seeds that ever reach the goal | compile s | train s | env steps/s |",
             "|---|---|---|---|---|---|---|---|"]
    for spec in specs:
        name, _, label = spec.partition(":")
        s = load_run(Path(root) / name)["summary"]

        def fmt(v):
            return "never" if v is None else str(v)

        lines.append(f"| {label or name} | {fmt(s['episodes_until_all_reached_goal_once'])} | "
                     f"{fmt(s['first_episode_all_success'])} | {s['final_mean_return']:.4f} | "
                     f"{s['fraction_learners_ever_success']:.2f} | {s['compile_s']:.1f} | {s['train_wall_s']:.1f} | "
                     f"{s['env_steps_per_s']:.3g} |")
    return "\n".join(lines) + "\n"


def quarters_table(root, specs: list[str]) -> str:
    """Markdown table for runs too short to converge (Fig. 5): episodes per learner, mean return of
    the first and last quarter of the episodes, the final return per learner (``summary.json``),
    the share of last-quarter episodes ended by the time limit, and learner control steps/s."""
    from ..envs.base import OUTCOME_TIMEOUT

    lines = ["| method | episodes | mean return, first → last quarter | final per learner | "
             "last quarter ended by the time limit | env steps/s |", "|---|---|---|---|---|---|"]
    for spec in specs:
        name, _, label = spec.partition(":")
        run = load_run(Path(root) / name)
        r, s = run["returns"], run["summary"]
        q = max(1, r.shape[1] // 4)
        timeout = (read_table(run["dir"] / "outcomes.csv")[:, -q:] == OUTCOME_TIMEOUT).mean()
        final = " / ".join(f"{v:.2f}" for v in s["final_return_per_learner"])
        lines.append(f"| {label or name} | {r.shape[1]} | {r[:, :q].mean():.3f} → {r[:, -q:].mean():.3f} | {final} | "
                     f"{100 * timeout:.0f} % | {s['env_steps_per_s']:.4g} |")
    return "\n".join(lines) + "\n"


def _t975(dof: float) -> float:
    """Student's t 97.5 % quantile for (possibly fractional) degrees of freedom (table, normal beyond 30)."""
    if dof >= len(T975):
        return 1.96
    lo = int(max(1, np.floor(dof)))
    hi = min(lo + 1, len(T975))
    w = dof - lo
    return float((1 - w) * T975[lo - 1] + w * T975[hi - 1])


def final_window(returns: np.ndarray, episodes: int, fraction: float = 0.1) -> np.ndarray:
    """Per learner: the mean return over the last ``fraction`` of the first ``episodes`` episodes."""
    k = max(1, int(round(episodes * fraction)))
    return np.asarray(returns, np.float64)[:, episodes - k:episodes].mean(axis=1)


def mean_ci(a: np.ndarray) -> tuple[float, float, float]:
    """(mean, low, high): the mean of ``a`` and its 95 % Student-t interval (n − 1 degrees of freedom;
    the mean itself for fewer than two values)."""
    a = np.asarray(a, np.float64)
    n = len(a)
    half = _t975(n - 1) * a.std(ddof=1) / np.sqrt(n) if n > 1 else 0.0
    return float(a.mean()), float(a.mean() - half), float(a.mean() + half)


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """(mean(a) − mean(b), low, high): the difference of means with its 95 % Welch interval."""
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1)) if va + vb > 0 else 1e9
    d, half = a.mean() - b.mean(), _t975(dof) * np.sqrt(va + vb)
    return float(d), float(d - half), float(d + half)


def claims_table(root, specs: list[str], reference: str = "DCOB") -> str:
    """§VI-C claims at equal episodes: every run's final-window return (last 10 % of the episodes that
    every run has completed; mean ± 95 % CI over learners) and its difference from ``reference`` (label)
    with the Welch 95 % interval; "lower"/"higher" only where the interval excludes 0."""
    runs = {}
    for spec in specs:
        name, _, label = spec.partition(":")
        runs[label or name] = load_run(Path(root) / name)["returns"]
    E = min(r.shape[1] for r in runs.values())
    finals = {k: final_window(r, E) for k, r in runs.items()}
    ref = finals[reference]
    lines = [f"Final window: episodes {E - max(1, int(round(E * 0.1))) + 1}–{E} of every learner.", "",
             f"| method | final-window return, mean [95 % CI] | difference from {reference} [95 % Welch CI] | verdict |",
             "|---|---|---|---|"]
    for k, f in finals.items():
        m, mlo, mhi = mean_ci(f)
        if k == reference:
            lines.append(f"| {k} | {m:.3f} [{mlo:.3f}, {mhi:.3f}] | — | — |")
            continue
        d, lo, hi = welch(f, ref)
        verdict = "lower" if hi < 0 else "higher" if lo > 0 else "not distinguishable"
        lines.append(f"| {k} | {m:.3f} [{mlo:.3f}, {mhi:.3f}] | "
                     f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}] | {verdict} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """``python -m wfjax.io.reporting [--quarters | --claims [--reference LABEL]] ROOT RUN[:LABEL] ...``:
    a Markdown table on standard output (default: the run summaries, :func:`table`)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m wfjax.io.reporting", description=main.__doc__)
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quarters", action="store_true", help="first/last-quarter returns (quarters_table)")
    mode.add_argument("--claims", action="store_true", help="final-window returns and differences (claims_table)")
    ap.add_argument("--reference", default="DCOB", help="--claims: the label the others are compared with")
    ap.add_argument("root", type=Path)
    ap.add_argument("specs", nargs="+", metavar="RUN[:LABEL]")
    a = ap.parse_args(argv)
    if a.reference != "DCOB" and not a.claims:
        ap.error("--reference only applies to --claims")
    if a.claims:
        labels = [s.partition(":")[2] or s.partition(":")[0] for s in a.specs]
        if a.reference not in labels:
            ap.error(f"--reference {a.reference!r} is none of the runs' labels: {', '.join(labels)}")
        print(claims_table(a.root, a.specs, a.reference), end="")
    else:
        print((quarters_table if a.quarters else table)(a.root, a.specs), end="")


if __name__ == "__main__":
    main()
