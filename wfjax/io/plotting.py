"""Figures: learning curves (Fig. 3 / Fig. 5 style) and the maze map with basis functions and paths
(Fig. 2 style). Matplotlib with the non-interactive Agg backend; files are written atomically.

Matplotlib (about a second to import) is imported on the first figure, not with this module;
:func:`preload` imports it in a background thread while the caller does something else (compiling).
"""

from __future__ import annotations

import functools
import sys
import os
from pathlib import Path

import numpy as np

from . import preload as _preload


def preload() -> None:
    """Start importing matplotlib (Agg) in a background thread; the first figure waits for it."""
    _preload.start("matplotlib", _pyplot)


@functools.cache
def _pyplot():
    """``matplotlib.pyplot`` with the Agg backend (imported once, on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pyplot():
    """``matplotlib.pyplot`` (Agg), waiting for a running :func:`preload`."""
    _preload.wait("matplotlib")
    return _pyplot()


def _save(fig, path):
    plt = pyplot()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def learning_curve(returns: np.ndarray, path, title: str = "", log_x: bool = True):
    """Mean return over learners per episode, with the 10-90% band across learners."""
    plt = pyplot()
    ep = np.arange(1, returns.shape[1] + 1)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.fill_between(ep, np.percentile(returns, 10, 0), np.percentile(returns, 90, 0), alpha=0.25, lw=0)
    ax.plot(ep, returns.mean(0), lw=1)
    if log_x:
        ax.set_xscale("log")
    ax.set(xlabel="episode", ylabel="return", title=title or f"mean over {returns.shape[0]} learners")
    ax.grid(alpha=0.3)
    _save(fig, path)


def setting_curves(curves: dict[str, np.ndarray], best: str, path, title: str = "", log_x: bool = True):
    """A sweep's learning curves: every setting's mean return per episode (over its seeds), the
    ``best`` one in colour and drawn last, the others grey; each labelled in the legend (best first)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    others = [k for k in curves if k != best]
    for i, label in enumerate(others):
        mean = curves[label]
        ax.plot(np.arange(1, len(mean) + 1), mean, lw=0.8, color=str(0.45 + 0.4 * i / max(len(others), 1)),
                label=label)
    ax.plot(np.arange(1, len(curves[best]) + 1), curves[best], lw=1.4, color="tab:red", label=f"{best} (best)")
    if log_x:
        ax.set_xscale("log")
    handles, labels = ax.get_legend_handles_labels()
    order = [len(labels) - 1, *range(len(labels) - 1)]  # the best first, then in the order given (rank)
    ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=7,
              ncol=1 + len(labels) // 12, loc="best")
    ax.set(xlabel="episode", ylabel="mean return over seeds", title=title)
    ax.grid(alpha=0.3)
    _save(fig, path)


def zoom_limits(tails: list[np.ndarray]) -> tuple[float, float]:
    """y-limits of the zoom panel: the curves whose median converged value lies within 10 % of the
    best one (to see small differences, as in Fig. 3), or every curve when no other is that close (a
    zoom on one curve alone would hide the comparison, as in Fig. 5a)."""
    best = max(float(np.median(t)) for t in tails)
    close = [t for t in tails if float(np.median(t)) >= best - 0.1 * max(abs(best), 1e-3)]
    vals = np.concatenate(close if len(close) > 1 else tails)
    lo, hi = float(np.percentile(vals, 2)), float(vals.max())
    pad = 0.05 * (hi - lo + 1e-9)
    return lo - pad, hi + pad


def overlay(curves: dict[str, np.ndarray], path, title: str = "", zoom_from: float | None = 0.5,
            log_x: bool = True, bands: dict[str, tuple[np.ndarray, np.ndarray]] | None = None):
    """Fig. 3 / Fig. 5: mean return per episode of several runs; with ``zoom_from`` a second panel
    zooms on the converged part (episodes after that fraction of the run); ``bands`` (label → (low,
    high)) are drawn shaded around their curves."""
    panels = 2 if zoom_from is not None else 1
    plt = pyplot()
    fig, axes = plt.subplots(1, panels, figsize=(6 * panels, 3.8), squeeze=False)
    for label, mean in curves.items():
        ep = np.arange(1, len(mean) + 1)
        line, = axes[0, 0].plot(ep, mean, lw=1, label=label)
        if bands and label in bands:
            axes[0, 0].fill_between(ep, *bands[label], color=line.get_color(), alpha=0.2, lw=0)
        if panels == 2:
            s = int(len(mean) * zoom_from)
            axes[0, 1].plot(ep[s:], mean[s:], lw=1, label=label)
    if log_x:
        axes[0, 0].set_xscale("log")
    axes[0, 0].set(xlabel="episode", ylabel="mean return")
    if panels == 2:  # above both panels, so a long title never runs into the zoom panel's
        fig.suptitle(title, fontsize=10)
    else:
        axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=8)
    if panels == 2:
        axes[0, 1].set(xlabel="episode", title="zoom on the converged part")
        axes[0, 1].set_ylim(*zoom_limits([m[int(len(m) * zoom_from):] for m in curves.values()]))
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    _save(fig, path)


MAP_REACH = 10.0  # map units (the maze is [-1, 1]²): a unit's drawn 1σ half-axes are clipped here


def unit_ellipses(mu: np.ndarray, cov: np.ndarray, path=None) -> list[tuple]:
    """(centre, width, height, angle in degrees) of each unit's 1σ ellipse in the first two state
    dimensions, for :func:`nav_map`. A degenerate unit would make matplotlib draw for ever (a
    precision of 1e-44 is an ellipse 1e22 wide): half-axes are clipped to :data:`MAP_REACH`, and a
    unit whose centre lies beyond it or whose covariance is not finite is left out, with one
    warning line naming ``path``."""
    out, clipped, skipped = [], 0, 0
    with np.errstate(all="ignore"):
        for m, c in zip(np.asarray(mu, np.float64), np.asarray(cov, np.float64)):
            c2 = c[:2, :2]
            if not (np.isfinite(m[:2]).all() and np.isfinite(c2).all() and np.abs(m[:2]).max() <= MAP_REACH):
                skipped += 1
                continue
            w, v = np.linalg.eigh(c2)
            sd = np.sqrt(np.clip(w, 0.0, None))
            if sd.max() > MAP_REACH:
                sd, clipped = np.minimum(sd, MAP_REACH), clipped + 1
            out.append((m[:2], 2 * sd[1], 2 * sd[0], float(np.degrees(np.arctan2(v[1, 1], v[0, 1])))))
    if clipped or skipped:
        print(f"warning: {path or 'the map'}: {clipped} basis unit(s) wider than {MAP_REACH:g} drawn clipped, "
              f"{skipped} with a centre off the map or a non-finite covariance left out", file=sys.stderr)
    return out


def nav_map(path, env, net=None, paths: list[np.ndarray] | None = None, title: str = "navigation map",
            groups: list[tuple[str, list[np.ndarray]]] | None = None):
    """Fig. 2: walls, wind rings, start, goal, BF ellipses (1σ) and greedy paths; ``groups`` (a
    sweep's settings, best first: (label, paths)) draws the first group's paths in colour, the
    others grey, one legend entry per group."""
    plt = pyplot()
    from matplotlib.patches import Circle, Ellipse

    fig, ax = plt.subplots(figsize=(5.2, 5.2))
    ax.add_patch(Circle((0, 0), 1.0, fill=True, color="tab:blue", alpha=0.06, lw=0))
    ax.add_patch(Circle((0, 0), 0.5, fill=True, color="white", lw=0))
    for r, lab in ((0.5, "wind 0.01"), (1.0, "wind 0.08")):
        ax.add_patch(Circle((0, 0), r, fill=False, ls="--", color="tab:blue", lw=0.8))
        ax.text(r * 0.71, r * 0.71, lab, fontsize=7, color="tab:blue")
    if net is not None:
        for m, width, height, ang in unit_ellipses(np.asarray(net.mu), net.covariance, path):
            ax.add_patch(Ellipse(m, width, height, angle=ang, fill=False, color="0.6", lw=0.5))
    for w in np.asarray(env.wall_array):
        ax.plot([w[0], w[2]], [w[1], w[3]], color="k", lw=2.5)
    ax.plot([-1, 1, 1, -1, -1], [-1, -1, 1, 1, -1], color="tab:red", lw=1)
    ax.add_patch(Circle(env.goal, env.goal_radius, color="tab:green", alpha=0.4))
    ax.plot(*env.start, "o", color="tab:orange", ms=7, label="start")
    for p in paths or []:
        ax.plot(p[:, 0], p[:, 1], lw=0.8, alpha=0.7)
    for g, (label, group) in reversed(list(enumerate(groups or []))):  # the best drawn last, on top
        for j, p in enumerate(group):
            ax.plot(p[:, 0], p[:, 1], lw=1.0 if g == 0 else 0.6, alpha=0.9 if g == 0 else 0.5,
                    color="tab:red" if g == 0 else str(0.3 + 0.5 * g / len(groups)), label=(f"{label} (best)" if g == 0 else label) if j == 0 else None)
    if groups:
        handles, labels = ax.get_legend_handles_labels()
        order = sorted(range(len(labels)), key=lambda i: not labels[i].endswith("(best)"))
        ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=6, loc="lower left",
                  ncol=1 + len(groups) // 10)
    ax.set(xlim=(-1.2, 1.2), ylim=(-1.2, 1.2), aspect="equal", title=title, xlabel="x1", ylabel="x2")
    _save(fig, path)
