"""The MuJoCo locomotion results (``results/gym``): DCOB, WF-DCOB and wire-fitting on Gymnasium's
hopper and walker2d, trained by ``results/gym/run.sh`` (a budget of control steps per learner).

Reads the run folders ``RUNS/<robot>-<method>`` (returns.csv, lengths.csv: each learner's episodes;
evaluation.json: the greedy evaluation; ``RUNS/<robot>-<method>.log``: the progress lines, whose
"steps N/…, T s" give the wall time at which the slowest learner had taken N steps) and writes
under ``--out``:

* ``curves.csv``: per robot, method, learner and bin of ``--bin`` control steps, the mean return of
  the episodes that ended in the bin and their number, and the wall time [s] at the bin's end;
* ``curves_steps.png``, ``curves_wall.png``: the mean over learners with its 95 % Student-t interval
  against control steps and against wall time;
* ``table.md``: the final return (episodes ending in the last ``--final`` steps), the greedy
  evaluation, the best learner, the Welch differences between the methods.

    python -m benchmarks.gym_report RUNS --out results/gym [--robots hopper]
"""

from __future__ import annotations

import argparse
import csv
import json
import re
from pathlib import Path

import numpy as np

from wfjax.io import plotting
from wfjax.io.reporting import mean_ci, welch

ROBOTS = ("hopper", "walker2d")
METHODS = (("dcob", "DCOB"), ("wfdcob", "WF-DCOB"), ("wf", "wire-fitting"))
PROGRESS = re.compile(r"^\w+/\w+: steps (\d+)/\d+ \(\d+%\), (\d+) s")


def learner_columns(path: Path) -> list[np.ndarray]:
    """Each learner's column of a ragged episode table (empty cells dropped)."""
    with open(path) as f:
        rows = list(csv.reader(f))[1:]
    cols = list(zip(*rows))[1:]
    return [np.array([float(v) for v in c if v != ""]) for c in cols]


def wall_clock(log: Path) -> tuple[np.ndarray, np.ndarray]:
    """(steps, seconds): the progress lines of a log, the seconds of a resumed session added to the
    training time of the sessions before it (compilation and start-up not counted)."""
    steps, secs, offset, last = [], [], 0.0, 0.0
    for line in log.read_text().splitlines():
        m = PROGRESS.match(line)
        if not m:
            continue
        n, t = int(m.group(1)), float(m.group(2))
        if t < last:  # a new session (resume) counts from 0 again
            offset += last
        last = t
        steps.append(n)
        secs.append(offset + t)
    return np.asarray(steps, float), np.asarray(secs, float)


def binned(returns: np.ndarray, lengths: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean return, count) of one learner's episodes by the bin of control steps in which each ended."""
    ends = np.cumsum(lengths)
    which = np.searchsorted(edges, ends, side="left") - 1
    mean, count = np.full(len(edges) - 1, np.nan), np.zeros(len(edges) - 1, int)
    for b in range(len(edges) - 1):
        sel = returns[which == b]
        count[b] = len(sel)
        if len(sel):
            mean[b] = sel.mean()
    return mean, count


def load(runs: Path, robot: str, method: str, edges: np.ndarray, final: int) -> dict:
    d = runs / f"{robot}-{method}"
    R, L = learner_columns(d / "returns.csv"), learner_columns(d / "lengths.csv")
    curves = [binned(r, ln, edges) for r, ln in zip(R, L)]
    budget = edges[-1]
    finals = np.array([r[np.cumsum(ln) > budget - final].mean() for r, ln in zip(R, L)])
    ev = json.loads((d / "evaluation.json").read_text())["policies"]["greedy"]["per_learner"]
    steps, secs = wall_clock(runs / f"{d.name}.log")
    return {"mean": np.array([c[0] for c in curves]), "count": np.array([c[1] for c in curves]),
            "final": finals, "greedy": np.array([p["mean_return"] for p in ev]),
            "greedy_length": np.array([p["mean_length"] for p in ev]), "episodes": np.array([len(r) for r in R]),
            "wall": np.interp(edges[1:], steps, secs), "train_s": float(secs[-1]) if len(secs) else float("nan")}


def band(ax, x, rows, label):
    """Mean over learners with its 95 % interval (bins where every learner has an episode)."""
    ok = ~np.isnan(rows).any(axis=0)
    stats = np.array([mean_ci(rows[:, b]) if ok[b] else (np.nan,) * 3 for b in range(rows.shape[1])])
    ax.plot(x, stats[:, 0], label=label)
    ax.fill_between(x, stats[:, 1], stats[:, 2], alpha=0.25)


def figures(data: dict, edges: np.ndarray, out: Path, robots) -> None:
    plt = plotting.pyplot()
    for kind, xlabel in (("steps", "control steps per learner"), ("wall", "wall time of the run [s]")):
        fig, axes = plt.subplots(1, len(robots), figsize=(5.5 * len(robots), 4), squeeze=False)
        for ax, robot in zip(axes[0], robots):
            for method, label in METHODS:
                run = data[robot, method]
                band(ax, edges[1:] if kind == "steps" else run["wall"], run["mean"], label)
            ax.set(title=f"{robot} (10 learners, mean and 95 % CI)", xlabel=xlabel, ylabel="episode return")
            ax.grid(alpha=0.3)
            ax.legend()
        fig.tight_layout()
        fig.savefig(out / f"curves_{kind}.png", dpi=110)
        plt.close(fig)


def write_curves(data: dict, edges: np.ndarray, out: Path) -> None:
    lines = ["robot,method,learner,steps_end,mean_return,episodes,wall_s"]
    for (robot, method), run in data.items():
        for s in range(run["mean"].shape[0]):
            for b in range(len(edges) - 1):
                lines.append(f"{robot},{method},{s},{int(edges[b + 1])},{run['mean'][s, b]:.6g},"
                             f"{run['count'][s, b]},{run['wall'][b]:.1f}")
    (out / "curves.csv").write_text("\n".join(lines) + "\n")


def fmt(m, lo, hi, digits=0):
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(data: dict, final: int, robots) -> str:
    out = [f"Final return: the mean return of each learner's episodes that ended in its last {final:,} control "
           "steps; greedy: the evaluation of the final parameters (10 episodes per learner, the greedy policy). "
           "Mean over the 10 learners [95 % Student-t interval].", "",
           "| robot | method | final return | greedy return | greedy episode length | best learner (greedy) | "
           "episodes per learner | training wall time [s] |", "|---|---|---|---|---|---|---|---|"]
    for robot in robots:
        for method, label in METHODS:
            r = data[robot, method]
            out.append(f"| {robot} | {label} | {fmt(*mean_ci(r['final']))} | {fmt(*mean_ci(r['greedy']))} | "
                       f"{r['greedy_length'].mean():.0f} | {r['greedy'].max():.0f} (learner {int(r['greedy'].argmax())}) | "
                       f"{int(np.median(r['episodes']))} (median) | {r['train_s']:.0f} |")
    out += ["", "Differences of the final returns (row − column method), 95 % Welch interval; *higher*/*lower* "
            "only where the interval excludes 0:", "", "| robot | comparison | difference | verdict |", "|---|---|---|---|"]
    for robot in robots:
        for (a, la), (b, lb) in ((METHODS[1], METHODS[0]), (METHODS[2], METHODS[0]), (METHODS[2], METHODS[1])):
            d, lo, hi = welch(data[robot, a]["final"], data[robot, b]["final"])
            verdict = "higher" if lo > 0 else "lower" if hi < 0 else "not distinguishable"
            out.append(f"| {robot} | {la} − {lb} | {fmt(d, lo, hi)} | {verdict} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--out", type=Path, default=Path("results/gym"))
    ap.add_argument("--budget", type=int, default=1_000_000, help="control steps per learner")
    ap.add_argument("--bin", type=int, default=20_000, help="control steps per curve bin")
    ap.add_argument("--final", type=int, default=100_000, help="control steps of the final window")
    ap.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated robots of RUNS")
    a = ap.parse_args(argv)
    robots = tuple(a.robots.split(","))
    edges = np.arange(0, a.budget + a.bin, a.bin, dtype=float)
    data = {(r, m): load(a.runs, r, m, edges, a.final) for r in robots for m, _ in METHODS}
    a.out.mkdir(parents=True, exist_ok=True)
    write_curves(data, edges, a.out)
    figures(data, edges, a.out, robots)
    (a.out / "table.md").write_text(table(data, a.final, robots))
    print((a.out / "table.md").read_text())


if __name__ == "__main__":
    main()
