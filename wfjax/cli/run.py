"""Training driver: a :class:`wfjax.train.batch.Batch` (the learners, their memory check, the chunk
compiled once ahead of time) with its run folder: wires the host loop's hooks
(:mod:`wfjax.train.hostloop`: progress, checkpoint cadence, Ctrl-C, time limit, the non-finite stop
or drop) and writes the run folder (:mod:`wfjax.io.runfiles`), plus, after training on the maze:

    map.png        (maze) walls, wind, BFs and every learner's greedy path after training

A :class:`Run` without a folder (``run_dir=None``: :func:`wfjax.train`'s ``out=None``) trains the same
way and writes nothing.
"""

from __future__ import annotations

from concurrent import futures
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import jax
import numpy as np

from ..core.schema import CheckpointConfig, LogConfig, checkpoint_config
from ..io import plotting, runfiles, sweep
from ..io.checkpoint import TrainingInterrupted, saved_steps
from ..io.rundir import RunLock
from ..train import hostloop, sharding
from ..train.batch import Batch, machine
from . import config as config_mod


class NonFiniteError(RuntimeError):
    """A learner produced a non-finite update; the run was stopped after saving its logs."""


def at_once_message(step: int | None) -> str:
    """What a second Ctrl-C (or one in the middle of a chunk) tells: the last checkpoint step, if any."""
    if step is None:
        return "interrupted at once: no checkpoint was saved"
    return f"interrupted at once: not saved; the last checkpoint is step {step}"


class NoLock:
    """The lock of a run without a folder: nothing to hold."""

    def acquire(self) -> "NoLock":
        return self

    def release(self) -> None:
        pass


class Run(Batch):
    """A training run that owns its run folder (see module docstring): a :class:`Batch` of the
    configuration ``cfg`` (a composed config dict, built here, or a built
    :class:`wfjax.cli.config.Config`) with the folder ``run_dir``'s files, lock, checkpoints, hooks
    and figures. ``run_dir`` None: a run that writes nothing (no folder, no checkpoints, no figures;
    :meth:`train` keeps the logs in :attr:`episodes`)."""

    def __init__(self, cfg, run_dir: Path | None):
        super().__init__(cfg if isinstance(cfg, config_mod.Config) else config_mod.build(cfg))
        self.dir = None if run_dir is None else Path(run_dir)
        self.lock = NoLock() if self.dir is None else RunLock(self.dir, held_elsewhere=not sharding.is_primary())
        self.episodes = None  # the logs of the last :meth:`train` (:class:`wfjax.io.runfiles.Episodes`)
        self.summary = None  # and its summary (summary.json's content)
        self._window = None  # (width, the compiled slice of :meth:`_episode_window`)

    def write_start(self):
        if self.dir is not None and sharding.is_primary():  # several processes: process 0 writes the run folder
            runfiles.write_start(self.dir, self.resolved, self.learner_table(), self.aset.net)

    def write_logs(self, rec, summary_extra: dict, episodes: int | None = None, counts=None,
                   diverged=None) -> dict:
        """Write the per-episode tables, summary and curve (:func:`wfjax.io.runfiles.write_logs`): the
        first ``episodes`` episodes of every learner, or with ``counts`` (episodes completed per
        learner) each learner's own episodes in ragged tables (empty cells below), a ``diverged``
        learner's next episode marked with the outcome "diverged". The summary and curve cover the
        episodes all learners that did not diverge have completed (all learners when every one
        diverged). ``rec.terms`` (the reward terms' episode sums) go to terms.csv and the summary."""
        returns, lengths, outcomes = (sharding.to_host(a)[: self.n] for a in (rec.returns, rec.lengths, rec.outcomes))
        terms = getattr(rec, "terms", None)  # logs without term sums (hand-made tables): no terms.csv
        terms = None if terms is None else sharding.to_host(terms)[: self.n]
        eps = runfiles.Episodes.select(returns, lengths, outcomes, episodes=episodes,
                                       counts=None if counts is None else np.asarray(counts)[: self.n],
                                       diverged=None if diverged is None else np.asarray(diverged)[: self.n],
                                       terms=terms, term_names=self.env.reward_terms)
        self.episodes = eps
        goal = self.env.capabilities.goal_state
        if self.dir is None or not sharding.is_primary():
            return runfiles.summarize(eps, summary_extra, goal)
        c = self.config
        return runfiles.write_logs(self.dir, eps, summary_extra, f"{c.method.name} on {c.task}", self.sweep_of, goal)

    @property
    def sweep_of(self) -> tuple[list[dict], int] | None:
        """(settings, seeds) of a sweep (:mod:`wfjax.io.sweep`), None for a plain run."""
        return (self.settings, self.seeds) if len(self.settings) > 1 or self.config.sweep else None

    def nav_figure(self, params, compiled=None):
        """map.png: every learner's greedy path from its own start (keys: :meth:`map_keys`);
        ``compiled``: :meth:`compile_map`'s result."""
        from ..train.rollout import rollouts

        params = jax.tree.map(lambda a: sharding.to_host(a)[: self.n], params)
        if self.dir is None or not sharding.is_primary():
            return
        ep = rollouts(self.trainer, params, self.map_keys(), self.MAP_STEPS, observations=True, compiled=compiled)
        steps = ep.steps[:, 0]
        paths = [ep.observations[s, 0, : int(steps[s]) + 1] for s in range(self.n)]
        ok = int((ep.outcomes == 2).sum())
        title = f"greedy paths after training ({ok}/{self.n} reach the goal)"
        groups = sweep.path_groups(self.dir, paths, self.seeds) if self.sweep_of else None
        plotting.nav_map(self.dir / "map.png", self.env, self.aset.net, None if groups else paths, title, groups)

    # -- checkpoints, resume (wfjax.io.checkpoint) ------------------------------------------------------
    @classmethod
    def from_dir(cls, run_dir, session=None) -> "Run":
        """The run of an existing run folder, rebuilt from its ``config.yaml`` (which must resolve to
        itself again: a hand-edited or foreign config is a one-line CheckpointError); ``session``:
        the command's :class:`wfjax.core.schema.Session` where it has parsed one."""
        from ..io import checkpoint as ck

        stored = ck.load_config(run_dir)
        try:
            recorded = config_mod.recorded_basis(Path(run_dir), stored)
            run = cls(config_mod.build(ck.config_from_resolved(stored), session, recorded), Path(run_dir))
        except (config_mod.ConfigError, ValueError, TypeError, KeyError, OSError) as e:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} cannot be rebuilt: {e}") from None
        run.check_basis()
        diff = ck.config_diff(ck.normalize(stored), ck.normalize(run.resolved), added_ok=True)
        if diff:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} does not resolve to itself ({diff[0]})")
        added = ck.added_keys(ck.normalize(stored), ck.normalize(run.resolved))
        if added:
            sharding.note(f"warning: {Path(run_dir) / 'config.yaml'} predates the option(s) {', '.join(added)}; "
                          "using these defaults")
        return run

    def check_basis(self) -> None:
        """The run's basis set is the one its folder recorded (``bf.sha256``): an edited ``bf=`` file
        is a one-line CheckpointError (resume and evaluate; :func:`wfjax.io.runfiles.check_basis`)."""
        from ..io.checkpoint import CheckpointError

        try:
            runfiles.check_basis(self.dir, self.aset.net, (self.resolved.get("bf") or {}).get("path") or "task.bf")
        except runfiles.BasisChanged as e:
            raise CheckpointError(str(e)) from None

    def abstract_carry(self, n: int | None = None, episodes: int | None = None):
        """ShapeDtypeStructs of the carry of ``n`` learners (default: this run's padded batch, with the
        learner sharding) and ``episodes`` (default: the run's): the restore target. A checkpoint saved
        on another CPU device count holds the batch padded to that count; it is read onto one device and
        re-padded (:meth:`repad`); one saved before the run was extended holds fewer episodes
        (:meth:`extend`)."""
        from ..io.checkpoint import CheckpointError, with_sharding

        n = self.n_padded if n is None else n
        if n < self.n:
            raise CheckpointError(f"the checkpoint's batch of {n} learners does not match the run's {self.n} learners")
        on = sharding.spec(self.mesh) if n == self.n_padded else sharding.whole(self.mesh)
        return with_sharding(self.carry_shapes(n, episodes), on)

    def checkpoints(self, keep: int | None = 3, create: bool = True):
        from ..io.checkpoint import Checkpoints

        if self.dir is None:
            raise ValueError("checkpoints belong to a run folder: this run has none (run_dir=None)")
        return Checkpoints(self.dir, keep=keep, create=create)

    def restore(self, step: int | None = None, checkpoints=None):
        """(carry, meta, step) of checkpoint ``step`` (None: the latest readable one) of this run,
        re-padded to this run's batch when it was saved on another CPU device count."""
        ckpts = checkpoints or self.checkpoints(keep=None, create=False)
        carry, meta, step = ckpts.restore(self.abstract_carry, step, config=self.resolved)
        return self.repad(self.extend(carry)), meta, step

    def checkpoint_meta(self, carry, chunks: int, reason: str) -> dict:
        from ..io.checkpoint import config_hash

        ep = sharding.to_host(carry[0].episode)[: self.n]
        return {"chunks": int(chunks), "chunk_iterations": self.chunk, "episodes_min": int(ep.min()),
                "episodes_max": int(ep.max()), "episodes_target": self.loop.episodes, "learners": self.n,
                "reason": reason, "config_hash": config_hash(self.resolved), "config": self.resolved}

    def train(self, progress: bool = True, carry=None, on_chunk=None,
              checkpoint: CheckpointConfig | Mapping | None = None,
              resume: bool = False, time_limit: float | None = None, on_nonfinite: str = "stop",
              log: LogConfig | Mapping | None = None) -> dict:
        """Train to the end; returns the summary. ``on_chunk(carry, chunks_done)`` is called after
        every chunk (``chunks_done`` counts from the start of the run, resumed or not).

        ``checkpoint`` (a :class:`wfjax.core.schema.CheckpointConfig` or a mapping of its keys,
        e.g. {"every_episodes": N, "every_chunks": M, "keep": K, "min_interval_s": S}, missing keys
        taking the schema defaults; None: no checkpoints) saves the carry to ``checkpoints/`` at
        chunk boundaries whenever the slowest learner has passed another multiple of N episodes (or
        every M chunks) and at least S seconds have passed since the last such save, at the end, and on Ctrl-C: the
        first Ctrl-C finishes the running chunk, saves, writes the logs of the episodes every
        learner has completed (``stopped_by_interrupt`` in the summary; no map.png) and raises
        :class:`TrainingInterrupted`; a second one stops at once (the last checkpoint stays).
        ``resume`` continues from the latest readable checkpoint of this run folder (results
        identical to an uninterrupted run).
        ``time_limit`` (seconds of training): stop at the first chunk boundary past it; the logs
        then hold the episodes every learner has completed (``stopped_by_time_limit`` in the summary).
        ``on_nonfinite``: what a learner's non-finite update does: "stop" the run at the next chunk
        boundary (:class:`NonFiniteError` after the logs are written) or "drop" that learner (it is
        frozen, its outcome marked "diverged", the others train on). Either way the logs keep every
        learner's completed episodes.

        ``log`` (a :class:`wfjax.core.schema.LogConfig` or a mapping of its keys): plain progress
        lines when stderr is not a terminal, TensorBoard event files (:mod:`wfjax.io.tensorboard`).

        The run folder is locked (``<run dir>/.lock``) while training; a second process training
        into it gets a one-line :class:`wfjax.io.rundir.RunFolderError`."""
        if on_nonfinite not in ("stop", "drop"):
            raise ValueError(f"on_nonfinite must be stop or drop, got {on_nonfinite!r}")
        if self.dir is None and (checkpoint is not None or resume):
            raise ValueError("checkpoint= and resume= need a run folder: this run has none (run_dir=None)")
        log = LogConfig.from_mapping(log) if isinstance(log, Mapping) else log
        if log is not None and log.tensorboard:
            from ..io.tensorboard import require

            require()  # before anything is compiled
        opts = TrainOptions(progress, on_chunk, checkpoint_config(checkpoint), resume, time_limit, on_nonfinite, log)
        self.lock.acquire()
        try:
            return self._train(opts, carry)
        finally:
            self.lock.release()

    def _episode_window(self, carry, lo: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(returns, lengths, outcomes) of episodes ``lo .. lo + width − 1`` (0-based) of every real
        learner, sliced on the devices (compiled once per ``width``): ``width`` columns reach the host."""
        if self._window is None or self._window[0] != width:
            def window(tables, start):
                return tuple(jax.lax.dynamic_slice_in_dim(a, start, width, axis=1) for a in tables)

            self._window = (width, jax.jit(window))
        rec = carry[1]
        host = sharding.to_host(self._window[1]((rec.returns, rec.lengths, rec.outcomes), lo))
        return tuple(a[: self.n] for a in host)

    def _live_log(self, carry):
        """The ``log.tensorboard`` hook (:class:`wfjax.io.tensorboard.LiveLog`): the run's learners in
        the run folder and, for a sweep, each setting's in ``settings/<setting>/``."""
        from ..envs.base import OUTCOME_FAILURE, OUTCOME_INVALID, OUTCOME_SUCCESS, OUTCOME_TIMEOUT
        from ..io import tensorboard

        table = self.learner_table()
        tau0, rate, floor = (np.asarray([r[k] for r in table], np.float32) for k in ("tau0", "tau_decay", "tau_min"))
        # τ0·exp(−δτ·N_eps), floored (eq. 18; wfjax.core.learner.decayed), on the host
        taus = lambda ep: np.maximum(tau0 * np.exp(-rate * np.asarray(ep, np.float32)), np.minimum(floor, tau0))  # noqa: E731
        groups = [("", np.arange(self.n))]
        if self.sweep_of:
            groups += [(f"settings/{tensorboard.setting_folder(sweep.label(st))}",
                        np.arange(i * self.seeds, (i + 1) * self.seeds)) for i, st in enumerate(self.settings)]
        codes = ((OUTCOME_SUCCESS,) if self.env.capabilities.goal_state else ()) + \
            (OUTCOME_FAILURE, OUTCOME_TIMEOUT, OUTCOME_INVALID)
        counters = lambda c: (self._counters(c[0])[0], self._live(c[0]), self._counters(c[0])[2].sum())  # noqa: E731
        width = min(self.chunk, 256, self.loop.episodes)  # a chunk of N iterations ends at most N episodes
        return tensorboard.LiveLog(self.dir, self.loop.episodes, width, counters,
                                   lambda c, lo: self._episode_window(c, lo, width), taus, groups, codes, carry,
                                   write=sharding.is_primary())

    def _train(self, opts: TrainOptions, carry) -> dict:
        from ..io.checkpoint import clean_tmp
        from ..io.checkpoint import preload as preload_orbax

        if self.dir is not None and sharding.is_primary():
            clean_tmp(self.dir)  # the lock is held: tmp folders are left by killed saves
        if self.dir is not None:
            plotting.preload()  # matplotlib and orbax import while the chunk compiles
        if opts.checkpoint is not None or opts.resume:
            preload_orbax()
        saver, state = self._start(opts, carry)
        finished = lambda c: self._done(c[0], opts.on_nonfinite)  # noqa: E731
        compiled, compile_s = (None, 0.0) if finished(state.carry) else self.compile(state.carry)  # resumed a finished run
        if compiled is not None:
            self.check_compiled_memory(compiled)
        map_rollout = None
        if self.env.capabilities.draws_map and self.dir is not None and sharding.is_primary():  # compiles while the chunks train
            pool = futures.ThreadPoolExecutor(1, "wfjax-map")
            map_rollout = pool.submit(self.compile_map, state.carry)
            pool.shutdown(wait=False)
        if opts.checkpoint is not None and not opts.resume:
            saver = hostloop.Saver(self.checkpoints(keep=opts.keep, create=True), self.checkpoint_meta)
        chunks0, steps0 = state.chunks, int(sharding.to_host(state.carry[0].env_steps).sum())
        try:
            reason = hostloop.run_chunks(compiled, state, finished, self._hooks(opts, state, saver))
        except KeyboardInterrupt:
            if saver is None:
                raise
            step = (saved_steps(self.dir) or [saver.step])[-1]  # the disk's, should a save have ended meanwhile
            raise TrainingInterrupted(at_once_message(step), step, state.signal) from None
        jax.block_until_ready(state.carry)
        wall = state.elapsed()
        steps = int(sharding.to_host(state.carry[0].env_steps).sum()) - steps0
        extra = {"compile_s": round(compile_s, 3), "train_wall_s": round(wall, 3),
                 "total_wall_s": round(wall + compile_s, 3), "env_steps": steps,
                 "env_steps_per_s": round(steps / max(wall, 1e-9), 1), "chunks": state.chunks,
                 "chunk_iterations": self.chunk, "machine": machine()}
        if opts.resume:
            extra.update(resumed_from_chunk=chunks0, chunks_this_session=state.chunks - chunks0)
        return self._finish(opts, state, saver, reason, extra, map_rollout)

    def _start(self, opts: TrainOptions, carry) -> tuple[hostloop.Saver | None, hostloop.LoopState]:
        """(saver, loop state) to start from: the latest checkpoint on resume (its saver), else
        ``carry`` or the initial carry (no saver yet); writes the run folder's first files."""
        saver, chunks = None, 0
        if opts.resume:
            ckpts = self.checkpoints(keep=opts.keep, create=False)
            if carry is not None:
                raise ValueError("train: pass either carry or resume=True, not both")
            carry, meta, chunks = self.restore(checkpoints=ckpts)
            saver = hostloop.Saver(ckpts, self.checkpoint_meta, step=chunks)
            sharding.note(f"resuming {self.dir} from checkpoint step {chunks} (chunk {chunks}, "
                          f"{meta['episodes_min']}/{self.loop.episodes} episodes done by every learner)")
        self.write_start()
        return saver, hostloop.LoopState(self.init() if carry is None else carry, chunks, agree=sharding.agree)

    def _hooks(self, opts: TrainOptions, state: hostloop.LoopState, saver) -> list:
        """The host loop's hooks, in the order they run after a chunk."""
        hooks = []
        if opts.on_nonfinite == "drop":
            dropped = lambda c: set(np.flatnonzero(~self._live(c[0])).tolist())  # noqa: E731
            hooks.append(hostloop.DropNotice(dropped, lambda c, new: self._diverged(c[0], new)[0], state.carry,
                                             warn=sharding.note))
        log = opts.log or LogConfig()
        if opts.progress:
            desc = f"{self.config.method.name}/{self.config.task}"
            steps = self.loop.env_steps
            hooks.append(hostloop.Progress(self.loop.episodes if steps is None else steps, desc,
                                           self._progress_stats if steps is None else self._progress_steps,
                                           state.carry, show=sharding.is_primary(),
                                           plain_every_s=log.progress_every_s, unit="ep" if steps is None else "steps"))
        if log.tensorboard:
            hooks.append(self._live_log(state.carry))
        if saver is not None:
            hooks.append(hostloop.CheckpointCadence(saver, opts.every_episodes, opts.every_chunks, self.loop.episodes,
                                                    lambda c: self._slowest(c[0]), self._slowest(state.carry[0]),
                                                    opts.min_interval_s))
        if opts.on_chunk is not None:
            hooks.append(hostloop.OnChunk(opts.on_chunk))
        if saver is not None:
            hooks.append(hostloop.Interrupt("\ninterrupt: finishing the running chunk, then saving a checkpoint "
                                            "(Ctrl-C or the signal again to stop at once)"))
        if opts.time_limit is not None:
            hooks.append(hostloop.TimeLimit(opts.time_limit))
        return hooks

    def _finish(self, opts: TrainOptions, state: hostloop.LoopState, saver, reason: str, extra: dict,
                map_rollout: futures.Future | None = None) -> dict:
        """Save the last checkpoint, write the logs (and, at the end, the nav map, with the roll-out
        compiled by ``map_rollout`` where given); raise
        TrainingInterrupted after a Ctrl-C and NonFiniteError after a stop on a non-finite update."""
        L, rec = state.carry
        live = self._live(L)
        stopped = opts.on_nonfinite == "stop" and not live.all()
        interrupted = reason == "interrupt"
        if saver is not None:
            saver.save(state.carry, state.chunks, "interrupt" if interrupted else "nonfinite" if stopped else "final")
            extra["checkpoints"] = saver.checkpoints.steps()
        self.carry = state.carry
        done, E = self._slowest(L), self.loop.episodes
        short = not self._finished(L).all()
        budget = self.loop.env_steps is not None
        extra["on_nonfinite"] = opts.on_nonfinite
        if interrupted:
            extra["stopped_by_interrupt"] = True
        elif short and not stopped:
            extra["stopped_by_time_limit"] = True
        if done < E and not stopped and not budget:
            extra["episodes_completed"] = done
        if budget:
            extra["env_steps_per_learner"] = [int(n) for n in self._counters(L)[2]]
        if live.all() and budget:  # a step budget: each learner its own episodes (a ragged table)
            summary = self.write_logs(rec, extra, counts=self._counters(L)[0], diverged=~live)
        elif live.all():
            summary = self.write_logs(rec, extra, episodes=max(done, 1) if done < E else None)
        else:
            extra["diverged_learners"] = self._diverged(L)
            summary = self.write_logs(rec, extra, counts=self._counters(L)[0], diverged=~live)
        self.summary = summary
        if interrupted:
            raise TrainingInterrupted(f"interrupted: checkpoint step {state.chunks} saved in {saver.checkpoints.path}; "
                                      f"continue with python scripts/train.py resume={self.dir}", state.chunks,
                                      state.signal)
        if self.env.capabilities.draws_map and self.dir is not None:
            self.nav_figure(L.params, None if map_rollout is None else map_rollout.result())
        if stopped:
            raise self._nonfinite_error(L)
        return summary

    def _nonfinite_error(self, L) -> NonFiniteError:
        d = self._diverged(L)[0]
        return NonFiniteError(
            f"learner {d['learner']} (setting {d['setting']}, seed index {d['seed_index']}) produced a non-finite "
            f"update in episode {d['episode']}; run stopped, the logs keep every learner's completed episodes "
            f"{'(the run has no folder)' if self.dir is None else f'in {self.dir}'} "
            "(on_nonfinite=drop trains the other learners on)")


@dataclass(frozen=True)
class TrainOptions:
    """The run-time settings of :meth:`Run.train` (see there); ``checkpoint`` None: no checkpoints
    (on resume the run's existing ones are kept as the schema's ``keep`` says, none added
    periodically)."""

    progress: bool
    on_chunk: Callable | None
    checkpoint: CheckpointConfig | None
    resume: bool
    time_limit: float | None
    on_nonfinite: str
    log: LogConfig | None = None  # live metrics (None: the schema's defaults)

    @property
    def keep(self) -> int | None:
        return (self.checkpoint or CheckpointConfig()).keep

    @property
    def every_episodes(self) -> int:
        return self.checkpoint.every_episodes if self.checkpoint else 0

    @property
    def every_chunks(self) -> int:
        return self.checkpoint.every_chunks if self.checkpoint else 0

    @property
    def min_interval_s(self) -> float:
        return self.checkpoint.min_interval_s if self.checkpoint else 0.0
