"""The library face: ``wfjax.train(...)`` trains what ``wfjax-train`` trains with the same overrides
and returns the results as arrays (docs/library.md).

    import wfjax
    r = wfjax.train("task=nav", "method=dcob", "seeds=2", "episodes=20")   # out=None: writes nothing
    r.returns.shape                                                           # (20, 2): episodes x learners

The layers underneath, each usable on its own: :func:`spec` (the overrides composed and validated
once into a :class:`wfjax.cli.config.Config`: env, action set, learner, loop), a
:class:`wfjax.train.batch.Batch` of its learners (init, compile, run chunks; no folder) and a
:class:`wfjax.cli.run.Run` (a Batch that owns a run folder: files, lock, checkpoints, hooks, figures;
with no folder it writes nothing).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Result:
    """What :func:`train` returns.

    ``returns``, ``lengths``, ``outcomes``: (episodes, learners) arrays, the cells of the run
    folder's returns.csv, lengths.csv and outcomes.csv (returns float32, as trained; the CSV prints
    them with ``%.6g``). Where learners completed different numbers of episodes (a stop on a
    non-finite update, ``on_nonfinite=drop``) the cells past a learner's own episodes, empty in the
    CSVs, are NaN (returns) and 0 (lengths, outcomes; 0 is no outcome code), and all three have the
    rows of outcomes.csv (which marks a diverged learner's next episode). ``summary``: the
    content of summary.json; ``learners``: the learner table (learners.csv: learner, setting, seed
    index, hyper-parameters); ``config``: the resolved configuration (config.yaml); ``carry``: the
    final training carry (every learner's state and logs, padding learners included, on the
    devices); ``params``: the real learners' parameters on the host; ``run_dir``: the run folder,
    None when nothing was written. ``terms``: (episodes, learners, T) float32, each reward term's
    sum over the episode (the rows of terms.csv; T = len(``term_names``), the task's
    ``reward_terms``; T = 0 for a task without terms; NaN past a learner's own episodes and for
    episodes logged before the records kept the terms); the terms of an episode add up to its
    return to float32 rounding."""

    returns: np.ndarray
    lengths: np.ndarray
    outcomes: np.ndarray
    summary: dict
    learners: list[dict]
    config: dict
    carry: Any
    params: Any
    run_dir: Path | None
    terms: np.ndarray | None = None
    term_names: tuple[str, ...] = ()


def overrides_of(overrides, options: dict) -> list[str]:
    """The ``key=value`` strings of positional overrides and keyword ones (``seeds=2``,
    ``progress=False``, ``sweep__tau0=[0.1, 5]``: ``__`` stands for the dot of a section)."""
    def text(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if v is None:
            return "null"
        if isinstance(v, (list, tuple)):
            return "[" + ",".join(text(x) for x in v) + "]"
        return str(v)

    for arg in overrides:
        if not isinstance(arg, str):
            raise TypeError(f"overrides are key=value strings, got {arg!r}")
    return [*overrides, *(f"{k.replace('__', '.')}={text(v)}" for k, v in options.items())]


def _given(argv: list[str], key: str) -> str | None:
    return next((a.split("=", 1)[1] for a in argv if "=" in a and a.split("=", 1)[0].lstrip("+~") == key), None)


def prepare_process(argv: list[str]) -> None:
    """What the training command sets before JAX starts (the CPU device count, the persistent
    compilation cache), where JAX has not started yet in this process; else the process keeps
    its devices (the run then records the ones it trains on)."""
    if "jax" in sys.modules:
        return
    from ..core.schema import ConfigError
    from ..train.devices import configure_compile_cache, configure_from_argv

    try:
        configure_from_argv(argv)
    except SystemExit:  # its one-line error is printed
        raise ConfigError(f"cpu_devices must be a positive integer or auto, got {_given(argv, 'cpu_devices')!r}") from None
    configure_compile_cache()


def spec(*overrides: str, **options):
    """The validated configuration of the overrides (:class:`wfjax.cli.config.Config`: every
    section parsed once, the env and action set built); a one-line ConfigError for bad input."""
    from ..core.schema import Session
    from .config import build
    from .train import compose

    argv = overrides_of(overrides, options)
    prepare_process(argv)
    cfg = compose(argv)
    return build(cfg, Session.from_mapping(cfg))


def batch(*overrides: str, **options):
    """A :class:`wfjax.train.batch.Batch` of the overrides' learners (no run folder)."""
    from ..train.batch import Batch

    return Batch(spec(*overrides, **options))


def result_of(run) -> Result:
    """The :class:`Result` of a trained :class:`wfjax.cli.run.Run`."""
    import jax

    from ..train import sharding

    eps = run.episodes
    rows = int(eps.marked.max(initial=0))
    shown = np.arange(rows)[:, None] < eps.shown[None, :]
    marked = np.arange(rows)[:, None] < eps.marked[None, :]
    returns = np.where(shown, eps.returns[:, :rows].T, np.float32(np.nan)) if eps.ragged else eps.returns.T
    lengths = np.where(shown, eps.lengths[:, :rows].T, 0) if eps.ragged else eps.lengths.T
    outcomes = np.where(marked, eps.outcome_table[:, :rows].T, 0) if eps.ragged else eps.outcome_table.T
    terms = None if eps.terms is None else eps.terms.transpose(1, 0, 2)
    if terms is not None and eps.ragged:
        terms = np.where(shown[..., None], terms[:rows], np.float32(np.nan))
    params = jax.tree.map(lambda a: sharding.to_host(a)[: run.n], run.carry[0].params)
    return Result(returns=np.ascontiguousarray(returns), lengths=np.ascontiguousarray(lengths),
                  outcomes=np.ascontiguousarray(outcomes), summary=run.summary, learners=run.learner_table(),
                  config=run.resolved, carry=run.carry, params=params, run_dir=run.dir,
                  terms=None if terms is None else np.ascontiguousarray(terms, np.float32),
                  term_names=tuple(eps.term_names))


def evaluate(run_dir: str | Path, write: bool = True, **options) -> dict:
    """Evaluate a run folder's checkpoint as ``wfjax-evaluate run=<run_dir>`` does
    (:func:`wfjax.cli.evaluate.evaluate`; ``options``: its keys, e.g. ``episodes=10``,
    ``boltzmann=True``, ``step=3``); ``write`` False: nothing is written. In a fresh process the CPU
    device count is the run's, as the command sets it."""
    if "jax" not in sys.modules:
        from ..train.devices import configure_compile_cache, configure_from_argv

        configure_from_argv([f"run={run_dir}"], default=None, run_key="run")
        configure_compile_cache()
    from .evaluate import evaluate as evaluate_run

    return evaluate_run(run_dir, write=write, **options)


def train(*overrides: str, out: str | Path | None = None, **options) -> Result:
    """Train as ``wfjax-train`` does with the same ``key=value`` overrides (and keyword ones:
    ``train(task="nav", seeds=2)``) and return a :class:`Result`. ``out`` None: nothing is written
    (no run folder, no checkpoints, no figures, no exported programs; JAX's persistent compilation
    cache aside); ``out=DIR``: the run folder ``DIR/<name>`` the command writes (``resume=`` a run
    folder continues it). Bad input is a one-line :class:`wfjax.core.schema.ConfigError` (or
    :class:`wfjax.io.checkpoint.CheckpointError`); a stop on a non-finite update raises
    :class:`wfjax.cli.run.NonFiniteError` with the result so far as its ``result``."""
    from .run import NonFiniteError
    from .train import configure, start

    argv = overrides_of(overrides, options)
    if out is not None:
        argv.append(f"out={out}")
    resume = _given(argv, "resume")
    resume = None if resume in (None, "", "null", "None") else resume
    folder = out is not None or resume is not None
    if not folder and _given(argv, "out") is not None:
        raise ValueError("train(): give the run folder's parent as the keyword out=, not as an out= override")
    prepare_process(argv)
    if folder:
        run, opts, ckpt = start(argv, resume)
        from ..train.devices import program_cache_dir

        if program_cache_dir() is not None:
            from ..train.programs import ProgramCache

            run.programs = ProgramCache(program_cache_dir())
    else:
        run, opts, _ = configure(argv, folder=False)
        ckpt = None
    try:
        run.train(progress=opts.progress, checkpoint=ckpt, resume=resume is not None,
                  time_limit=opts.time_limit_s, on_nonfinite=opts.on_nonfinite)
    except NonFiniteError as e:
        e.result = result_of(run)
        raise
    finally:
        run.lock.release()
    return result_of(run)
