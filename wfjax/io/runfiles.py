"""The files of a run folder, each written atomically (a crash or kill leaves the old file or the
new one, never half of one):

    config.yaml    resolved configuration (every default filled in)
    learners.csv   learner index → setting, seed index and hyper-parameters
    bf.dat         the basis functions used
    returns.csv    per-episode returns, one row per episode, one column per learner
    lengths.csv    per-episode lengths (control steps)
    outcomes.csv   per-episode outcome codes (1 timeout, 2 success, 3 failure, 4 invalid, 5 diverged)
    terms.csv      (tasks with reward terms) per-episode sum of each reward term: one row per learner
                   and episode (``learner,episode,<term>,...``); the terms of an episode add up to its
                   return (to float32 rounding); ``nan`` for episodes logged before the records kept them
    summary.json   summary statistics, timings and throughput
    checkpoint.json  the run's ``checkpoint.keep`` (:func:`write_keep`), which its resumes keep
    bf.sha256      the digest of bf.dat's basis set (:func:`basis_digest`)
    curve.png      learning curve (mean over the learners that did not diverge; a sweep's: one curve per
                   setting, the best in colour)
    sweep.*        (sweeps) per-setting summaries, ranked table and best curves (:mod:`wfjax.io.sweep`)

The functions here take arrays and plain values (no run object): :mod:`wfjax.cli.run` decides what to
write and when.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from . import metrics, plotting, sweep
from ..core import ngnet
from ..envs.base import OUTCOME_DIVERGED, OUTCOME_NAMES


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through ``<path>.tmp``, fsync'd, then renamed over ``path``."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_table(path: Path, values: np.ndarray, fmt: str, counts: np.ndarray | None = None) -> None:
    """Episode × learner table (the transpose of the (learners, episodes) array); with ``counts``,
    learner s has its first ``counts[s]`` episodes and empty cells below (a ragged table)."""
    counts = np.full(values.shape[0], values.shape[1]) if counts is None else np.asarray(counts)
    header = "episode," + ",".join(f"learner{s}" for s in range(values.shape[0]))
    rows = [f"{e + 1}," + ",".join(fmt % v if e < c else "" for v, c in zip(values[:, e], counts))
            for e in range(min(values.shape[1], int(counts.max(initial=0))))]
    atomic_write(path, header + "\n" + "\n".join(rows) + "\n")


def write_start(run_dir: Path, resolved: dict, learners: list[dict], net) -> None:
    """The files a run writes before training: config.yaml, learners.csv and bf.dat."""
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(run_dir / "config.yaml", yaml.safe_dump(resolved, sort_keys=False))
    atomic_write(run_dir / "learners.csv", ",".join(learners[0]) + "\n" +
                 "\n".join(",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in r.values())
                           for r in learners) + "\n")
    if not (run_dir / "bf.dat").exists():  # a resume keeps the record of the basis the run trained with
        ngnet.save_dat(net, run_dir / "bf.dat")
        atomic_write(run_dir / BF_DIGEST, f"{basis_digest(net)}  bf.dat\n")


KEEP_FILE = "checkpoint.json"


def write_keep(run_dir: Path, keep: int | None) -> None:
    """Record the run's ``checkpoint.keep`` (None: every checkpoint), which its resumes honour
    unless they set it (:func:`read_keep`)."""
    atomic_write(Path(run_dir) / KEEP_FILE, json.dumps({"keep": keep}) + "\n")


def read_keep(run_dir: Path) -> tuple[bool, int | None]:
    """(recorded, keep) of a run folder; (False, None) where nothing (readable) is recorded (runs
    trained before the record: the schema's default applies)."""
    try:
        keep = json.loads((Path(run_dir) / KEEP_FILE).read_text())["keep"]
    except (OSError, ValueError, KeyError, TypeError):
        return False, None
    if keep is None or (isinstance(keep, int) and not isinstance(keep, bool) and keep >= 1):
        return True, keep
    return False, None


BF_DIGEST = "bf.sha256"  # the digest of the basis set in bf.dat (:func:`basis_digest`), sha256sum's layout


def basis_digest(net) -> str:
    """SHA-256 of a basis set's float32 centres and precisions (shapes included): equal digests,
    bit-identical units."""
    h = hashlib.sha256()
    for a in (net.mu, net.prec):
        a = np.ascontiguousarray(np.asarray(a, np.float32))
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


class BasisChanged(ValueError):
    """The basis functions a run folder rebuilds differ from those it trained with (one line)."""


def check_basis(run_dir: Path, net, source: str) -> None:
    """The basis set ``net`` (rebuilt from ``source``) must be the one the run trained with: the
    digest recorded in ``bf.sha256`` (else the arrays of the run's ``bf.dat``). A run folder with
    neither is not checked. A one-line :class:`BasisChanged` otherwise."""
    run_dir = Path(run_dir)
    have = basis_digest(net)
    try:
        want = (run_dir / BF_DIGEST).read_text().split()[0]
    except (OSError, IndexError, ValueError):
        if not (run_dir / "bf.dat").is_file():
            return
        try:
            want = basis_digest(ngnet.load_dat(run_dir / "bf.dat"))
        except (OSError, ValueError) as e:
            raise BasisChanged(f"{run_dir / 'bf.dat'} (the run's record of its basis functions) cannot be read: "
                               f"{e}") from None
    if have != want:
        raise BasisChanged(f"the basis functions of {source} ({net.size} units, sha256 {have[:12]}) are not those "
                           f"{run_dir} trained with (sha256 {want[:12]}, kept in {run_dir / 'bf.dat'}): the file "
                           "changed after training; put the original back (the run's bf.dat is a copy)")


@dataclass(frozen=True)
class Episodes:
    """The episode logs of the real learners, (learners, episodes) arrays, and which cells to show.

    ``shown[s]``: episodes of learner s in returns.csv and lengths.csv; ``marked[s]``: rows of
    outcomes.csv, whose codes are ``outcome_table`` (one more row than ``shown`` for a diverged
    learner, its next episode marked "diverged"); ``keep``: the learners the summary and curve cover;
    ``ragged``: each learner shows its own episodes (the summary lists how many)."""

    returns: np.ndarray
    lengths: np.ndarray
    outcomes: np.ndarray
    outcome_table: np.ndarray
    shown: np.ndarray
    marked: np.ndarray
    keep: np.ndarray
    ragged: bool = False
    terms: np.ndarray | None = None  # (learners, episodes, T): each reward term's episode sum (T = len(term_names))
    term_names: tuple[str, ...] = ()

    @classmethod
    def select(cls, returns, lengths, outcomes, episodes: int | None = None, counts=None,
               diverged=None, terms=None, term_names=()) -> "Episodes":
        """The first ``episodes`` episodes of every learner (None: all), or with ``counts`` (episodes
        completed per learner) each learner's own episodes, a ``diverged`` learner's next episode
        marked "diverged" and left out of ``keep`` (unless every learner diverged); ``terms``
        (learners, episodes, T), the episode sums of the reward terms ``term_names``, go along."""
        keep = np.ones(returns.shape[0], bool)
        named = dict(term_names=tuple(term_names))
        if counts is None:
            returns, lengths, outcomes = (a[:, :episodes] for a in (returns, lengths, outcomes))
            terms = None if terms is None else terms[:, :episodes]
            shown = np.full(returns.shape[0], returns.shape[1])
            return cls(returns, lengths, outcomes, outcomes, shown, shown, keep, terms=terms, **named)
        shown = np.minimum(np.asarray(counts), returns.shape[1])
        div = np.zeros(returns.shape[0], bool) if diverged is None else np.asarray(diverged)
        marked = shown + (div & (shown < returns.shape[1]))
        oc = outcomes.copy()
        rows = np.flatnonzero(marked > shown)
        oc[rows, shown[rows]] = OUTCOME_DIVERGED
        return cls(returns, lengths, outcomes, oc, shown, marked, ~div if (~div).any() else keep, ragged=True,
                   terms=terms, **named)

    def common(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(returns, lengths, outcomes) of the first episodes every kept learner has completed (at
        least one), every learner's rows."""
        n = max(int(self.shown[self.keep].min()), 1)
        return self.returns[:, :n], self.lengths[:, :n], self.outcomes[:, :n]

    def common_terms(self) -> np.ndarray | None:
        """The reward terms (learners, episodes, T) of the episodes of :meth:`common` (None: the
        task names no terms)."""
        if not self.term_names or self.terms is None:
            return None
        return self.terms[:, : self.common()[0].shape[1]]


def write_terms(path: Path, terms: np.ndarray, names: tuple[str, ...], counts: np.ndarray) -> None:
    """terms.csv: ``learner,episode,<name>,...`` (1-based episodes), learner s's first ``counts[s]``
    episodes, one row each, learner by learner."""
    rows = [f"{s},{e + 1}," + ",".join("%.6g" % v for v in terms[s, e])
            for s in range(terms.shape[0]) for e in range(min(int(counts[s]), terms.shape[1]))]
    atomic_write(path, "learner,episode," + ",".join(names) + "\n" + "".join(r + "\n" for r in rows))


def write_logs(run_dir: Path, eps: Episodes, summary_extra: dict, title: str, sweep_of=None,
               goal: bool = True) -> dict:
    """returns/lengths/outcomes.csv, summary.json (:func:`wfjax.io.metrics.summarize` of the episodes
    every kept learner completed, then ``summary_extra``; goal statistics only where the task has a
    goal state, ``goal``), curve.png titled ``title`` and, with ``sweep_of`` = (settings, seeds), the
    sweep outputs (whose curve.png has one curve per setting). Returns the summary."""
    write_table(run_dir / "returns.csv", eps.returns, "%.6g", eps.shown)
    write_table(run_dir / "lengths.csv", eps.lengths, "%d", eps.shown)
    write_table(run_dir / "outcomes.csv", eps.outcome_table, "%d", eps.marked)
    if eps.term_names and eps.terms is not None:
        write_terms(run_dir / "terms.csv", eps.terms, eps.term_names, eps.shown)
    returns, lengths, outcomes = eps.common()
    keep = eps.keep
    if sweep_of is not None:
        sweep.write_outputs(run_dir, *sweep_of, returns, lengths, outcomes, atomic_write, keep=keep, goal=goal)
    summary = summarize(eps, summary_extra, goal)
    atomic_write(run_dir / "summary.json", json.dumps(summary, indent=1, default=float))
    if sweep_of is None:
        plotting.learning_curve(returns[keep], run_dir / "curve.png", f"{title} ({int(keep.sum())} learners)")
    return summary


def summarize(eps: Episodes, summary_extra: dict, goal: bool = True) -> dict:
    """summary.json's content (see :func:`write_logs`), written nowhere."""
    returns, lengths, outcomes = eps.common()
    keep = eps.keep
    summary = metrics.summarize(returns[keep], lengths[keep], outcomes[keep], goal=goal)
    terms = eps.common_terms()
    if terms is not None:
        summary.update(metrics.term_summary(terms[keep], eps.term_names, summary["final_window"]))
    if eps.ragged:
        summary["episodes_completed_per_learner"] = [int(c) for c in eps.shown]
    summary.update(summary_extra)
    summary["outcome_codes"] = dict(enumerate(OUTCOME_NAMES))
    return summary
