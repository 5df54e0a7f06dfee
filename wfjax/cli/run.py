"""Training driver: builds the batch, checks its memory, compiles the chunk once (ahead of time),
wires the host loop's hooks (:mod:`wfjax.train.hostloop`: progress, checkpoint cadence, Ctrl-C, time
limit, the non-finite stop or drop) and writes the run folder (:mod:`wfjax.io.runfiles`), plus, after
training on the maze:

    map.png        (maze) walls, wind, BFs and every learner's greedy path after training
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import platform
import time
from concurrent import futures
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ..core.learner import SWEEPABLE, Hyper
from ..core.schema import CheckpointConfig, checkpoint_config
from ..io import plotting, runfiles, sweep
from ..io.checkpoint import TrainingInterrupted, saved_steps
from ..io.rundir import RunLock
from ..train import hostloop, sharding
from ..train.trainer import Trainer
from . import config as config_mod


class NonFiniteError(RuntimeError):
    """A learner produced a non-finite update; the run was stopped after saving its logs."""


def host_memory() -> int | None:
    """Bytes of host memory available now (``MemAvailable``; else the free pages); None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            info = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in f if line.strip()}
        return info["MemAvailable"]
    except (OSError, KeyError, ValueError, IndexError):
        try:
            return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return None


def available_memory(mesh) -> tuple[int | None, str]:
    """(bytes free for the carry on each device of ``mesh``, what they are): the host's available
    memory on the CPU (all CPU devices share it, so it is divided among them), else the smallest
    free device memory (``memory_stats``); None where unknown."""
    devs = [d for d in mesh.devices.flat if d.process_index == jax.process_index()]
    if devs[0].platform == "cpu":
        free = host_memory()
        return (None, "host memory") if free is None else (free // len(devs), "available host memory")
    stats = [d.memory_stats() or {} for d in devs]
    if not all("bytes_limit" in s for s in stats):
        return None, f"{devs[0].platform} memory"
    return min(s["bytes_limit"] - s.get("bytes_in_use", 0) for s in stats), f"free {devs[0].device_kind} memory"


def at_once_message(step: int | None) -> str:
    """What a second Ctrl-C (or one in the middle of a chunk) tells: the last checkpoint step, if any."""
    if step is None:
        return "interrupted at once: no checkpoint was saved"
    return f"interrupted at once: not saved; the last checkpoint is step {step}"


def gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB"


def machine() -> dict:
    dev = jax.devices()
    return {"platform": dev[0].platform, "device": dev[0].device_kind, "devices": len(dev),
            "processes": jax.process_count(),
            "cpu_count": os.cpu_count(), "python": platform.python_version(), "jax": jax.__version__,
            "processor": platform.processor() or platform.machine()}


def learner_keys(seed: int, n: int) -> jax.Array:
    """Key of learner s = fold_in(PRNGKey(seed), s): a learner's stream does not depend on the batch."""
    base = jax.random.PRNGKey(seed)
    return jax.vmap(lambda s: jax.random.fold_in(base, s))(jnp.arange(n))


class Run:
    """A configured training run (see module docstring)."""

    def __init__(self, cfg: dict, run_dir: Path):
        self.config = c = config_mod.build(cfg)
        self.env, self.aset, self.lcfg, self.loop = c.env, c.aset, c.learner, c.loop
        self.trainer = Trainer(self.env, self.aset, self.lcfg, self.loop)
        self.dir = Path(run_dir)
        self.chunk = c.run.chunk
        self.seeds = c.run.seeds
        self.settings = sweep.grid(c.sweep)
        self.n = len(self.settings) * self.seeds  # real learners (setting-major: setting·seeds + seed)
        self.mesh, self.n_padded = sharding.learner_mesh(self.n, c.run.devices, c.run.pad)
        # written to config.yaml (with the CPU devices the run trains on, which resume and evaluation
        # reuse by default, so that they compute bitwise as the run did); its hash tags the checkpoints
        cpu_devices = sharding.cpu_devices_of(self.mesh)
        self.resolved = {**c.resolved, "cpu_devices": cpu_devices}
        if self.env.capabilities.physics_engine:  # one C MuJoCo Batch per CPU device of this process
            self.env.share_cores(sharding.local_devices(self.mesh) if cpu_devices else 1)
        self.lock = RunLock(self.dir, held_elsewhere=not sharding.is_primary())
        self._read = None  # the last carry's counters on the host (:meth:`_counters`)
        self._pick = None  # the compiled pick of :meth:`_latest_returns`
        self.programs = None  # a ProgramCache for the chunk (:meth:`compile`); the training command sets one

    def carry_shapes(self, n: int | None = None, episodes: int | None = None):
        """ShapeDtypeStructs of the carry of ``n`` learners (default: the padded batch) with episode
        buffers of ``episodes`` (default: the run's), traced without allocating anything
        (``jax.eval_shape`` of the vmapped ``init_learner``)."""
        n = self.n_padded if n is None else int(n)
        trainer = self.trainer if episodes is None else \
            Trainer(self.env, self.aset, self.lcfg, dataclasses.replace(self.loop, episodes=int(episodes)))
        hyp = Hyper(**{k: jax.ShapeDtypeStruct((n,), jnp.float32) for k in SWEEPABLE})
        keys = jax.ShapeDtypeStruct((n, 2), jnp.uint32)
        return jax.eval_shape(jax.vmap(trainer.init_learner), keys, hyp, jax.ShapeDtypeStruct((n,), jnp.bool_))

    def carry_bytes(self, n: int | None = None) -> int:
        """Bytes of the training carry of ``n`` learners (default: the padded batch)."""
        return int(sum(x.size * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(self.carry_shapes(n))))

    def check_memory(self) -> int:
        """Refuse (one-line ConfigError) a batch whose carry cannot fit the memory available to the
        run's devices, before anything is allocated or written; returns the carry's bytes."""
        per = self.carry_bytes(1)
        need = per * self.n_padded
        free, what = available_memory(self.mesh)
        ndev = self.mesh.devices.size
        if free is not None and need / ndev > free:
            where = f" per device ({ndev} devices)" if ndev > 1 else ""
            raise config_mod.ConfigError(
                f"{self.n} learners do not fit: the training carry needs about {gib(need / ndev)}{where} "
                f"({per:,} bytes per learner, {self.loop.episodes} episodes of logs) but only {gib(free)} of {what} "
                f"is left; use fewer seeds/settings or episodes, or more devices")
        return need

    def check_compiled_memory(self, compiled) -> None:
        """Refuse (one-line ConfigError) a compiled chunk whose peak (:func:`wfjax.train.memory.compiled_peak`:
        the carry plus XLA's scratch, which grows with the batch and the basis set) exceeds the memory
        available to each device, before it runs."""
        from ..train.memory import compiled_peak

        peak, (free, what) = compiled_peak(compiled), available_memory(self.mesh)
        if peak is not None and free is not None and peak > free:
            raise config_mod.ConfigError(
                f"{self.n} learners with {self.aset.net.size} basis units do not fit: the compiled chunk needs about "
                f"{gib(peak)} per device (carry and XLA's scratch) but only {gib(free)} of {what} is left; use fewer "
                "seeds/settings, episodes or basis units, or more devices")

    def learner_table(self) -> list[dict]:
        """Learner index → (setting, seed index, hyper-parameters)."""
        base = self.lcfg.schedule()
        return [{"learner": i * self.seeds + s, "setting": i, "seed_index": s, **base, **st}
                for i, st in enumerate(self.settings) for s in range(self.seeds)]

    def init(self):
        """The initial carry of every learner (padding learners start finished), sharded."""
        table = self.learner_table()
        pad = self.n_padded - self.n
        rows = table + [table[-1]] * pad
        hyp = Hyper(**{k: jnp.asarray([r[k] for r in rows], jnp.float32) for k in SWEEPABLE})
        seeds = jnp.asarray([r["seed_index"] for r in rows])
        base = jax.random.PRNGKey(self.config.run.seed)
        keys = jax.vmap(lambda s: jax.random.fold_in(base, s))(seeds)
        padding = jnp.arange(self.n_padded) >= self.n
        init = jax.jit(jax.vmap(self.trainer.init_learner), out_shardings=sharding.spec(self.mesh))
        return init(keys, hyp, padding)

    def compile(self, carry):
        """Ahead-of-time compile of one chunk: the run never compiles again. Each device runs the
        chunk on its own shard of learners (``shard_map``): no communication inside the loop. With
        :attr:`programs` (a :class:`wfjax.train.programs.ProgramCache`) the chunk's exported program
        is reused from an earlier run of the same configuration (not with ``physics=mujoco``, whose
        C MuJoCo call belongs to this process)."""
        t0 = time.perf_counter()
        local = sharding.per_shard(lambda c: self.trainer.run_chunk(c, self.chunk), self.mesh)
        compiled = None
        host_physics = self.env.capabilities.physics_engine and self.env.physics == "mujoco"
        if self.programs is not None and not host_physics:
            compiled = self.programs.compile("chunk", local, carry, self.program_description(), donate=True)
        if compiled is None:
            sh = sharding.spec(self.mesh)
            compiled = jax.jit(local, donate_argnums=0, in_shardings=(sh,), out_shardings=sh).lower(carry).compile()
        return compiled, time.perf_counter() - t0

    def program_description(self) -> dict:
        """What the run's traced programs are built from besides the code: the resolved
        configuration and the contents of a basis-function file outside the package."""
        bf, out = self.resolved.get("bf") or {}, {"config": self.resolved}
        path = Path(str(bf.get("path", "")))
        if bf.get("kind") == "file" and path.is_file():
            out["bf_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
        return out

    def write_start(self):
        if sharding.is_primary():  # several processes: process 0 writes the run folder
            runfiles.write_start(self.dir, self.resolved, self.learner_table(), self.aset.net)

    def write_logs(self, rec, summary_extra: dict, episodes: int | None = None, counts=None,
                   diverged=None) -> dict:
        """Write the per-episode tables, summary and curve (:func:`wfjax.io.runfiles.write_logs`): the
        first ``episodes`` episodes of every learner, or with ``counts`` (episodes completed per
        learner) each learner's own episodes in ragged tables (empty cells below), a ``diverged``
        learner's next episode marked with the outcome "diverged". The summary and curve cover the
        episodes all learners that did not diverge have completed (all learners when every one
        diverged)."""
        logs = (sharding.to_host(a)[: self.n] for a in (rec.returns, rec.lengths, rec.outcomes))
        eps = runfiles.Episodes.select(*logs, episodes=episodes,
                                       counts=None if counts is None else np.asarray(counts)[: self.n],
                                       diverged=None if diverged is None else np.asarray(diverged)[: self.n])
        if not sharding.is_primary():
            return runfiles.summarize(eps, summary_extra)
        c = self.config
        sweep_of = (self.settings, self.seeds) if len(self.settings) > 1 or c.sweep else None
        return runfiles.write_logs(self.dir, eps, summary_extra, f"{c.method.name} on {c.task}", sweep_of)

    MAP_STEPS = 2000  # control steps of each greedy path in map.png

    def map_keys(self) -> jax.Array:
        """The keys of the map's greedy paths, (n, 1, 2): learner s's is ``learner_keys(seed + 7919)[s]``."""
        return learner_keys(self.resolved["seed"] + 7919, self.n)[:, None]

    def compile_map(self, carry):
        """The map's greedy roll-out compiled for this run's shapes (:func:`compile_rollouts`); the
        training command runs it in a background thread while the chunks train."""
        from ..train.rollout import compile_rollouts

        params = jax.tree.map(lambda a: jax.ShapeDtypeStruct((self.n, *a.shape[1:]), a.dtype), carry[0].params)
        return compile_rollouts(self.trainer, params, jax.eval_shape(self.map_keys), self.MAP_STEPS,
                                observations=True)

    def nav_figure(self, params, compiled=None):
        """map.png: every learner's greedy path from its own start (keys: :meth:`map_keys`);
        ``compiled``: :meth:`compile_map`'s result."""
        from ..train.rollout import rollouts

        params = jax.tree.map(lambda a: sharding.to_host(a)[: self.n], params)
        if not sharding.is_primary():
            return
        ep = rollouts(self.trainer, params, self.map_keys(), self.MAP_STEPS, observations=True, compiled=compiled)
        steps = ep.steps[:, 0]
        paths = [ep.observations[s, 0, : int(steps[s]) + 1] for s in range(self.n)]
        ok = int((ep.outcomes == 2).sum())
        plotting.nav_map(self.dir / "map.png", self.env, self.aset.net, paths,
                         f"greedy paths after training ({ok}/{self.n} reach the goal)")

    # -- checkpoints, resume (wfjax.io.checkpoint) ------------------------------------------------------
    @classmethod
    def from_dir(cls, run_dir) -> "Run":
        """The run of an existing run folder, rebuilt from its ``config.yaml`` (which must resolve to
        itself again: a hand-edited or foreign config is a one-line CheckpointError)."""
        from ..io import checkpoint as ck

        stored = ck.load_config(run_dir)
        try:
            run = cls(ck.config_from_resolved(stored), Path(run_dir))
        except (config_mod.ConfigError, ValueError, TypeError, KeyError, OSError) as e:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} cannot be rebuilt: {e}") from None
        try:
            runfiles.check_basis(run.dir, run.aset.net, (run.resolved.get("bf") or {}).get("path") or "task.bf")
        except runfiles.BasisChanged as e:
            raise ck.CheckpointError(str(e)) from None
        diff = ck.config_diff(ck.normalize(stored), ck.normalize(run.resolved), added_ok=True)
        if diff:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} does not resolve to itself ({diff[0]})")
        added = ck.added_keys(ck.normalize(stored), ck.normalize(run.resolved))
        if added:
            sharding.note(f"warning: {Path(run_dir) / 'config.yaml'} predates the option(s) {', '.join(added)}; "
                          "using these defaults")
        return run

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

    def extend(self, carry):
        """``carry`` of this run before it was extended (``resume=DIR episodes=N``: episode buffers
        shorter than the run's E) with buffers of E episodes, zero beyond the old ones, and its
        padding learners finished again (episode E); its real learners go on where they stopped, as
        in a run trained for E episodes from the start. A carry of E episodes is returned as it is."""
        L, rec = carry
        E, old = self.loop.episodes, rec.returns.shape[1]
        if old == E:
            return carry
        grow = lambda a: np.pad(sharding.to_host(a), ((0, 0), (0, E - old)))  # noqa: E731
        n = sharding.to_host(L.ep.n)
        n = np.where(np.arange(n.shape[0]) >= self.n, E, n).astype(n.dtype)
        out = type(carry)(L.replace(ep=L.ep.replace(n=n)), jax.tree.map(grow, rec))
        on = sharding.spec(self.mesh) if n.shape[0] == self.n_padded else sharding.whole(self.mesh)
        return jax.device_put(out, on)

    def repad(self, carry):
        """``carry`` with this run's padded batch and sharding: its real learners, then the padding
        learners of :meth:`init` (which start finished), in place of another device count's padding."""
        if jax.tree.leaves(carry)[0].shape[0] == self.n_padded:
            return carry
        n, fresh = self.n, self.init()
        joined = jax.tree.map(lambda c, f: np.concatenate([sharding.to_host(c)[:n], sharding.to_host(f)[n:]]),
                              carry, fresh)
        return jax.device_put(joined, sharding.spec(self.mesh))

    def checkpoints(self, keep: int | None = 3, create: bool = True):
        from ..io.checkpoint import Checkpoints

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
              resume: bool = False, time_limit: float | None = None, on_nonfinite: str = "stop") -> dict:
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

        The run folder is locked (``<run dir>/.lock``) while training; a second process training
        into it gets a one-line :class:`wfjax.io.rundir.RunFolderError`."""
        if on_nonfinite not in ("stop", "drop"):
            raise ValueError(f"on_nonfinite must be stop or drop, got {on_nonfinite!r}")
        opts = TrainOptions(progress, on_chunk, checkpoint_config(checkpoint), resume, time_limit, on_nonfinite)
        self.lock.acquire()
        try:
            return self._train(opts, carry)
        finally:
            self.lock.release()

    def _counters(self, L) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(episode, bad_episode, env_steps) of the real learners on the host, read once per carry:
        the checks and hooks after a chunk all use them (with several processes, one gather)."""
        if self._read is None or self._read[0] is not L.episode:
            host = sharding.to_host((L.episode, L.bad_episode, L.env_steps))
            self._read = (L.episode, tuple(a[: self.n] for a in host))
        return self._read[1]

    def _live(self, L) -> np.ndarray:
        """Real learners whose updates stayed finite."""
        return self._counters(L)[1] < 0

    def _done(self, L, on_nonfinite: str) -> bool:
        """Training is over: every learner finished (or, with "drop", finished or diverged); with
        "stop", also as soon as any learner diverged."""
        ep, live = self._counters(L)[0], self._live(L)
        if on_nonfinite == "stop":
            return bool((~live).any() or (ep >= self.loop.episodes).all())
        return bool(((ep >= self.loop.episodes) | ~live).all())

    def _slowest(self, L) -> int:
        """Episodes done by the slowest learner that has not diverged (all learners if none is left)."""
        ep, live = self._counters(L)[0], self._live(L)
        return int(ep[live].min() if live.any() else ep.min())

    def _diverged(self, L, which=None) -> list[dict]:
        """learner, setting, seed index and 1-based episode of every diverged learner (or of ``which``)."""
        bad = self._counters(L)[1]
        table = self.learner_table()
        which = np.flatnonzero(bad >= 0) if which is None else which
        return [{"learner": int(s), "setting": table[s]["setting"], "seed_index": table[s]["seed_index"],
                 "episode": int(bad[s]) + 1} for s in which]

    def _latest_returns(self, carry) -> np.ndarray:
        """Every real learner's return of its latest episode (its first before one ended), picked on
        the devices: one number per learner reaches the host (with several processes, one small
        gather), not the whole (learners × episodes) table."""
        if self._pick is None:
            def pick(c):
                returns, episode = c
                return jnp.take_along_axis(returns, jnp.clip(episode - 1, 0, returns.shape[1] - 1)[:, None], axis=1)[:, 0]

            self._pick = jax.jit(sharding.per_shard(pick, self.mesh))
        return sharding.to_host(self._pick((carry[1].returns, carry[0].episode)))[: self.n]

    def _progress_stats(self, carry) -> tuple[int, int, float]:
        """(episodes of the slowest learner, total env steps, mean return of every learner's latest episode)."""
        L = carry[0]
        return self._slowest(L), int(self._counters(L)[2].sum()), float(self._latest_returns(carry).mean())

    def _train(self, opts: TrainOptions, carry) -> dict:
        from ..io.checkpoint import clean_tmp
        from ..io.checkpoint import preload as preload_orbax

        if sharding.is_primary():
            clean_tmp(self.dir)  # the lock is held: tmp folders are left by killed saves
        plotting.preload()  # matplotlib and orbax import while the chunk compiles
        if opts.checkpoint is not None or opts.resume:
            preload_orbax()
        saver, state = self._start(opts, carry)
        finished = lambda c: self._done(c[0], opts.on_nonfinite)  # noqa: E731
        compiled, compile_s = (None, 0.0) if finished(state.carry) else self.compile(state.carry)  # resumed a finished run
        if compiled is not None:
            self.check_compiled_memory(compiled)
        map_rollout = None
        if self.env.capabilities.draws_map and sharding.is_primary():  # compiles while the chunks train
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
        if opts.progress:
            desc = f"{self.config.method.name}/{self.config.task}"
            hooks.append(hostloop.Progress(self.loop.episodes, desc, self._progress_stats, state.carry,
                                           show=sharding.is_primary()))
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
        extra["on_nonfinite"] = opts.on_nonfinite
        if interrupted:
            extra["stopped_by_interrupt"] = True
        elif done < E and not stopped:
            extra["stopped_by_time_limit"] = True
        if done < E and not stopped:
            extra["episodes_completed"] = done
        if live.all():
            summary = self.write_logs(rec, extra, episodes=max(done, 1) if done < E else None)
        else:
            extra["diverged_learners"] = self._diverged(L)
            summary = self.write_logs(rec, extra, counts=self._counters(L)[0], diverged=~live)
        if interrupted:
            raise TrainingInterrupted(f"interrupted: checkpoint step {state.chunks} saved in {saver.checkpoints.path}; "
                                      f"continue with python scripts/train.py resume={self.dir}", state.chunks,
                                      state.signal)
        if self.env.capabilities.draws_map:
            self.nav_figure(L.params, None if map_rollout is None else map_rollout.result())
        if stopped:
            raise self._nonfinite_error(L)
        return summary

    def _nonfinite_error(self, L) -> NonFiniteError:
        d = self._diverged(L)[0]
        return NonFiniteError(
            f"learner {d['learner']} (setting {d['setting']}, seed index {d['seed_index']}) produced a non-finite "
            f"update in episode {d['episode']}; run stopped, the logs keep every learner's completed episodes in "
            f"{self.dir} (on_nonfinite=drop trains the other learners on)")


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
