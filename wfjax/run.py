"""Training driver: builds the batch, compiles the chunk once (ahead of time), runs chunks until
every learner has finished its episodes, shows progress, and writes the run folder:

    config.yaml    resolved configuration (every default filled in)
    bf.dat         the basis functions used
    returns.csv    per-episode returns, one row per episode, one column per learner
    lengths.csv    per-episode lengths (control steps)
    outcomes.csv   per-episode outcome codes (1 timeout, 2 success, 3 failure, 4 invalid)
    summary.json   summary statistics, timings and throughput
    curve.png      learning curve (mean over learners)
    map.png        (maze) walls, wind, BFs and every learner's greedy path after training
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from . import config as config_mod
from . import metrics, ngnet, plotting, sharding, sweep
from .envs.base import OUTCOME_DIVERGED, OUTCOME_NAMES
from .learner import SWEEPABLE, Hyper
from .rundir import RunLock
from .training import Trainer


class NonFiniteError(RuntimeError):
    """A learner produced a non-finite update; the run was stopped after saving its logs."""


def atomic_write(path: Path, text: str) -> None:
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


def available_memory(mesh) -> tuple[int | None, str]:
    """(bytes free for the carry on each device of ``mesh``, what they are): the host's available
    memory on the CPU (all CPU devices share it, so it is divided among them), else the smallest
    free device memory (``memory_stats``); None where unknown."""
    devs = list(mesh.devices.flat)
    if devs[0].platform == "cpu":
        try:
            with open("/proc/meminfo") as f:
                info = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in f if line.strip()}
            free = info["MemAvailable"]
        except (OSError, KeyError, ValueError, IndexError):
            try:
                free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            except (ValueError, OSError, AttributeError):
                return None, "host memory"
        return free // len(devs), "available host memory"
    stats = [d.memory_stats() or {} for d in devs]
    if not all("bytes_limit" in s for s in stats):
        return None, f"{devs[0].platform} memory"
    return min(s["bytes_limit"] - s.get("bytes_in_use", 0) for s in stats), f"free {devs[0].device_kind} memory"


def gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB"


def machine() -> dict:
    dev = jax.devices()
    return {"platform": dev[0].platform, "device": dev[0].device_kind, "devices": len(dev),
            "cpu_count": os.cpu_count(), "python": platform.python_version(), "jax": jax.__version__,
            "processor": platform.processor() or platform.machine()}


def learner_keys(seed: int, n: int) -> jax.Array:
    """Key of learner s = fold_in(PRNGKey(seed), s): a learner's stream does not depend on the batch."""
    base = jax.random.PRNGKey(seed)
    return jax.vmap(lambda s: jax.random.fold_in(base, s))(jnp.arange(n))


class Run:
    """A configured training run (see module docstring)."""

    def __init__(self, cfg: dict, run_dir: Path):
        self.env, self.aset, self.lcfg, self.loop, self.resolved = config_mod.build(cfg)
        self.trainer = Trainer(self.env, self.aset, self.lcfg, self.loop)
        self.dir = Path(run_dir)
        self.chunk = self.resolved["chunk"]
        self.seeds = self.resolved["seeds"]
        self.settings = sweep.grid(self.resolved.get("sweep") or {})
        self.n = len(self.settings) * self.seeds  # real learners (setting-major: setting·seeds + seed)
        self.mesh, self.n_padded = sharding.learner_mesh(self.n, self.resolved.get("devices"),
                                                         self.resolved.get("pad", True))
        self.lock = RunLock(self.dir)

    def carry_shapes(self, n: int | None = None):
        """ShapeDtypeStructs of the carry of ``n`` learners (default: the padded batch), traced
        without allocating anything (``jax.eval_shape`` of the vmapped ``init_learner``)."""
        n = self.n_padded if n is None else int(n)
        hyp = Hyper(**{k: jax.ShapeDtypeStruct((n,), jnp.float32) for k in SWEEPABLE})
        keys = jax.ShapeDtypeStruct((n, 2), jnp.uint32)
        return jax.eval_shape(jax.vmap(self.trainer.init_learner), keys, hyp, jax.ShapeDtypeStruct((n,), jnp.bool_))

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

    def learner_table(self) -> list[dict]:
        """Learner index → (setting, seed index, hyper-parameters)."""
        base = self.resolved["learner"]
        return [{"learner": i * self.seeds + s, "setting": i, "seed_index": s, **base, **st}
                for i, st in enumerate(self.settings) for s in range(self.seeds)]

    def init(self):
        """The initial carry of every learner (padding learners start finished), sharded."""
        table = self.learner_table()
        pad = self.n_padded - self.n
        rows = table + [table[-1]] * pad
        hyp = Hyper(**{k: jnp.asarray([r[k] for r in rows], jnp.float32) for k in SWEEPABLE})
        seeds = jnp.asarray([r["seed_index"] for r in rows])
        base = jax.random.PRNGKey(self.resolved["seed"])
        keys = jax.vmap(lambda s: jax.random.fold_in(base, s))(seeds)
        padding = jnp.arange(self.n_padded) >= self.n
        init = jax.jit(jax.vmap(self.trainer.init_learner), out_shardings=sharding.spec(self.mesh))
        return init(keys, hyp, padding)

    def compile(self, carry):
        """Ahead-of-time compile of one chunk: the run never compiles again. Each device runs the
        chunk on its own shard of learners (``shard_map``): no communication inside the loop."""
        t0 = time.perf_counter()
        sh = sharding.spec(self.mesh)
        local = sharding.per_shard(lambda c: self.trainer.run_chunk(c, self.chunk), self.mesh)
        fn = jax.jit(local, donate_argnums=0, in_shardings=(sh,), out_shardings=sh)
        compiled = fn.lower(carry).compile()
        return compiled, time.perf_counter() - t0

    def write_start(self):
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_write(self.dir / "config.yaml", yaml.safe_dump(self.resolved, sort_keys=False))
        table = self.learner_table()
        atomic_write(self.dir / "learners.csv", ",".join(table[0]) + "\n" +
                     "\n".join(",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in r.values())
                               for r in table) + "\n")
        ngnet.save_dat(self.aset.net, self.dir / "bf.dat")

    def write_logs(self, rec, summary_extra: dict, episodes: int | None = None, counts=None,
                   diverged=None) -> dict:
        """Write the per-episode tables, summary and curve: the first ``episodes`` episodes of every
        learner, or with ``counts`` (episodes completed per learner) each learner's own episodes in
        ragged tables (empty cells below), a ``diverged`` learner's next episode marked with the
        outcome "diverged". The summary and curve cover the episodes all learners that did not
        diverge have completed (all learners when every one diverged)."""
        returns, lengths, outcomes = (sharding.to_host(a)[: self.n] for a in (rec.returns, rec.lengths, rec.outcomes))
        keep = np.ones(self.n, bool)
        if counts is None:
            returns, lengths, outcomes = (a[:, :episodes] for a in (returns, lengths, outcomes))
            shown = np.full(self.n, returns.shape[1])
            marked, oc = shown, outcomes
        else:
            shown = np.minimum(np.asarray(counts)[: self.n], returns.shape[1])
            div = np.zeros(self.n, bool) if diverged is None else np.asarray(diverged)[: self.n]
            marked = shown + (div & (shown < returns.shape[1]))
            oc = outcomes.copy()
            rows = np.flatnonzero(marked > shown)
            oc[rows, shown[rows]] = OUTCOME_DIVERGED
            keep = ~div if (~div).any() else keep
        write_table(self.dir / "returns.csv", returns, "%.6g", shown)
        write_table(self.dir / "lengths.csv", lengths, "%d", shown)
        write_table(self.dir / "outcomes.csv", oc, "%d", marked)
        common = max(int(shown[keep].min()), 1)
        returns, lengths, outcomes = (a[:, :common] for a in (returns, lengths, outcomes))
        if len(self.settings) > 1 or self.resolved.get("sweep"):
            sweep.write_outputs(self.dir, self.settings, self.seeds, returns, lengths, outcomes, atomic_write,
                                keep=keep)
        summary = metrics.summarize(returns[keep], lengths[keep], outcomes[keep])
        if counts is not None:
            summary["episodes_completed_per_learner"] = [int(c) for c in shown]
        summary.update(summary_extra)
        summary["outcome_codes"] = dict(enumerate(OUTCOME_NAMES))
        atomic_write(self.dir / "summary.json", json.dumps(summary, indent=1, default=float))
        r = self.resolved
        plotting.learning_curve(returns[keep], self.dir / "curve.png",
                                f"{r['method']['name']} on {r['task']['name']} ({int(keep.sum())} learners)")
        return summary

    def nav_figure(self, params, max_steps: int = 2000):
        """map.png: every learner's greedy path from its own start (key of learner s:
        ``learner_keys(seed + 7919)``)."""
        from .evaluation import rollouts

        params = jax.tree.map(lambda a: np.asarray(a)[: self.n], params)
        keys = learner_keys(self.resolved["seed"] + 7919, self.n)[:, None]
        ep = rollouts(self.trainer, params, keys, max_steps, observations=True)
        steps = ep.steps[:, 0]
        paths = [ep.observations[s, 0, : int(steps[s]) + 1] for s in range(self.n)]
        ok = int((ep.outcomes == 2).sum())
        plotting.nav_map(self.dir / "map.png", self.env, self.aset.net, paths,
                         f"greedy paths after training ({ok}/{self.n} reach the goal)")

    # -- checkpoints, resume (wfjax.checkpoint) ------------------------------------------------------
    @classmethod
    def from_dir(cls, run_dir) -> "Run":
        """The run of an existing run folder, rebuilt from its ``config.yaml`` (which must resolve to
        itself again: a hand-edited or foreign config is a one-line CheckpointError)."""
        from . import checkpoint as ck

        stored = ck.load_config(run_dir)
        try:
            run = cls(ck.config_from_resolved(stored), Path(run_dir))
        except (config_mod.ConfigError, ValueError, TypeError, KeyError) as e:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} cannot be rebuilt: {e}") from None
        diff = ck.config_diff(ck.normalize(stored), ck.normalize(run.resolved), added_ok=True)
        if diff:
            raise ck.CheckpointError(f"{Path(run_dir) / 'config.yaml'} does not resolve to itself ({diff[0]})")
        added = ck.added_keys(ck.normalize(stored), ck.normalize(run.resolved))
        if added:
            import sys

            print(f"warning: {Path(run_dir) / 'config.yaml'} predates the option(s) {', '.join(added)}; "
                  "using these defaults", file=sys.stderr)
        return run

    def abstract_carry(self):
        """ShapeDtypeStructs (with the learner sharding) of the carry ``init`` makes: the restore target."""
        from .checkpoint import with_sharding

        return with_sharding(jax.eval_shape(self.init), sharding.spec(self.mesh))

    def checkpoints(self, keep: int | None = 3, create: bool = True):
        from .checkpoint import Checkpoints

        return Checkpoints(self.dir, keep=keep, create=create)

    def restore(self, step: int | None = None, checkpoints=None):
        """(carry, meta, step) of checkpoint ``step`` (None: the latest readable one) of this run."""
        ckpts = checkpoints or self.checkpoints(keep=None, create=False)
        return ckpts.restore(self.abstract_carry(), step, config=self.resolved)

    def checkpoint_meta(self, carry, chunks: int, reason: str) -> dict:
        from .checkpoint import config_hash

        ep = sharding.to_host(carry[0].episode)[: self.n]
        return {"chunks": int(chunks), "chunk_iterations": self.chunk, "episodes_min": int(ep.min()),
                "episodes_max": int(ep.max()), "episodes_target": self.loop.episodes, "learners": self.n,
                "reason": reason, "config_hash": config_hash(self.resolved), "config": self.resolved}

    def train(self, progress: bool = True, carry=None, on_chunk=None, checkpoint: dict | None = None,
              resume: bool = False, time_limit: float | None = None, on_nonfinite: str = "stop") -> dict:
        """Train to the end; returns the summary. ``on_chunk(carry, chunks_done)`` is called after
        every chunk (``chunks_done`` counts from the start of the run, resumed or not).

        ``checkpoint`` ({"every_episodes": N, "every_chunks": M, "keep": K}; None: no checkpoints)
        saves the carry to ``checkpoints/`` at chunk boundaries whenever the slowest learner has
        passed another multiple of N episodes (or every M chunks), at the end, and on Ctrl-C: the
        first Ctrl-C finishes the running chunk, saves and raises :class:`TrainingInterrupted`; a
        second one stops at once (the last checkpoint stays). ``resume`` continues from the latest
        readable checkpoint of this run folder (results identical to an uninterrupted run).
        ``time_limit`` (seconds of training): stop at the first chunk boundary past it; the logs
        then hold the episodes every learner has completed (``stopped_by_time_limit`` in the summary).
        ``on_nonfinite``: what a learner's non-finite update does: "stop" the run at the next chunk
        boundary (:class:`NonFiniteError` after the logs are written) or "drop" that learner (it is
        frozen, its outcome marked "diverged", the others train on). Either way the logs keep every
        learner's completed episodes.

        The run folder is locked (``<run dir>/.lock``) while training; a second process training
        into it gets a one-line :class:`wfjax.rundir.RunFolderError`."""
        if on_nonfinite not in ("stop", "drop"):
            raise ValueError(f"on_nonfinite must be stop or drop, got {on_nonfinite!r}")
        self.lock.acquire()
        try:
            return self._train(progress, carry, on_chunk, checkpoint, resume, time_limit, on_nonfinite)
        finally:
            self.lock.release()

    def _live(self, L) -> np.ndarray:
        """Real learners whose updates stayed finite."""
        return np.asarray(L.bad_episode)[: self.n] < 0

    def _done(self, L, on_nonfinite: str) -> bool:
        """Training is over: every learner finished (or, with "drop", finished or diverged); with
        "stop", also as soon as any learner diverged."""
        ep, live = np.asarray(L.episode)[: self.n], self._live(L)
        if on_nonfinite == "stop":
            return bool((~live).any() or (ep >= self.loop.episodes).all())
        return bool(((ep >= self.loop.episodes) | ~live).all())

    def _slowest(self, L) -> int:
        """Episodes done by the slowest learner that has not diverged (all learners if none is left)."""
        ep, live = np.asarray(L.episode)[: self.n], self._live(L)
        return int(ep[live].min() if live.any() else ep.min())

    def _diverged(self, L, which=None) -> list[dict]:
        """learner, setting, seed index and 1-based episode of every diverged learner (or of ``which``)."""
        bad = np.asarray(L.bad_episode)[: self.n]
        table = self.learner_table()
        which = np.flatnonzero(bad >= 0) if which is None else which
        return [{"learner": int(s), "setting": table[s]["setting"], "seed_index": table[s]["seed_index"],
                 "episode": int(bad[s]) + 1} for s in which]

    def _train(self, progress, carry, on_chunk, checkpoint, resume, time_limit, on_nonfinite) -> dict:
        import signal
        import sys
        import threading

        from .checkpoint import TrainingInterrupted, clean_tmp
        from .checkpoint import preload as preload_orbax

        ckpt = dict(checkpoint) if checkpoint is not None else None
        ckpts = None
        chunks = 0
        clean_tmp(self.dir)  # the lock is held: tmp folders are left by killed saves
        plotting.preload()  # matplotlib and orbax import while the chunk compiles
        if ckpt is not None or resume:
            preload_orbax()
            keep = (ckpt or {}).get("keep", 3)
        if resume:
            ckpts = self.checkpoints(keep=keep, create=False)
            if carry is not None:
                raise ValueError("train: pass either carry or resume=True, not both")
            carry, meta, chunks = self.restore(checkpoints=ckpts)
            print(f"resuming {self.dir} from checkpoint step {chunks} (chunk {chunks}, "
                  f"{meta['episodes_min']}/{self.loop.episodes} episodes done by every learner)", file=sys.stderr)
        self.write_start()
        carry = self.init() if carry is None else carry
        E = self.loop.episodes
        finished = self._done(carry[0], on_nonfinite)
        compiled, compile_s = (None, 0.0) if finished else self.compile(carry)  # resumed a finished run
        if ckpt is not None and not resume:
            ckpts = self.checkpoints(keep=keep, create=True)
        every_eps = int((ckpt or {}).get("every_episodes") or 0)
        every_chunks = int((ckpt or {}).get("every_chunks") or 0)
        chunks0 = chunks
        ep0 = self._slowest(carry[0])
        dropped = set(np.flatnonzero(~self._live(carry[0])).tolist())
        saved = {"step": chunks if resume else None, "next_ep": (ep0 // every_eps + 1) * every_eps if every_eps else None}

        def save(reason):
            if ckpts is None or saved["step"] == chunks:
                return
            ckpts.save(chunks, carry, self.checkpoint_meta(carry, chunks, reason))
            saved["step"] = chunks

        stop = {"requested": False, "forced": False}
        old_handler = None
        if ckpts is not None and threading.current_thread() is threading.main_thread():
            def on_sigint(signum, frame):
                if stop["requested"]:
                    stop["forced"] = True
                    raise KeyboardInterrupt
                stop["requested"] = True
                print("\ninterrupt: finishing the running chunk, then saving a checkpoint "
                      "(Ctrl-C again to stop at once)", file=sys.stderr)

            old_handler = signal.signal(signal.SIGINT, on_sigint)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=E, initial=ep0, desc=f"{self.resolved['method']['name']}/{self.resolved['task']['name']}",
                       unit="ep", dynamic_ncols=True)
        t0 = time.perf_counter()
        steps0 = int(np.asarray(carry[0].env_steps).sum())
        done_eps = ep0
        at_boundary = True
        try:
            while not self._done(carry[0], on_nonfinite):
                at_boundary = False
                carry = compiled(carry)
                chunks += 1
                at_boundary = True
                L, rec = carry
                ep = np.asarray(L.episode)
                lo = self._slowest(L)
                if on_nonfinite == "drop":
                    new = [s for s in np.flatnonzero(~self._live(L)) if s not in dropped]
                    if new:
                        dropped.update(int(s) for s in new)
                        d = self._diverged(L, new)[0]
                        print(f"warning: {len(new)} learner(s) dropped after a non-finite update (first: learner "
                              f"{d['learner']}, setting {d['setting']}, seed index {d['seed_index']}, episode "
                              f"{d['episode']}); the others train on (on_nonfinite=drop)", file=sys.stderr)
                if bar is not None:
                    bar.update(lo - done_eps)
                    done_eps = lo
                    elapsed = time.perf_counter() - t0
                    steps = int(np.asarray(L.env_steps).sum()) - steps0
                    recent = np.asarray(rec.returns)[np.arange(self.n), np.clip(ep[: self.n] - 1, 0, E - 1)]
                    bar.set_postfix(steps_s=f"{steps / max(elapsed, 1e-9):.3g}", ret=f"{recent.mean():.3g}")
                if ckpts is not None:
                    if every_eps and lo >= saved["next_ep"] and lo < E:
                        save("periodic")
                        saved["next_ep"] = (lo // every_eps + 1) * every_eps
                    elif every_chunks and chunks % every_chunks == 0 and lo < E:
                        save("periodic")
                if on_chunk is not None:
                    on_chunk(carry, chunks)
                if stop["requested"]:
                    raise KeyboardInterrupt
                if time_limit is not None and time.perf_counter() - t0 > time_limit:
                    break
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            if ckpts is None:
                raise
            if at_boundary and not stop["forced"]:
                save("interrupt")
                msg = (f"interrupted: checkpoint step {chunks} saved in {ckpts.path}; continue with "
                       f"python scripts/train.py resume={self.dir}")
            else:
                msg = (f"interrupted at once: not saved; the last checkpoint is step {saved['step']}"
                       if saved["step"] is not None else "interrupted at once: no checkpoint was saved")
            raise TrainingInterrupted(msg, saved["step"]) from None
        finally:
            if old_handler is not None:
                signal.signal(signal.SIGINT, old_handler)
        jax.block_until_ready(carry)
        wall = time.perf_counter() - t0
        if bar is not None:
            bar.close()
        L, rec = carry
        live = self._live(L)
        stopped = on_nonfinite == "stop" and not live.all()
        if ckpts is not None:
            save("nonfinite" if stopped else "final")
        steps = int(np.asarray(L.env_steps).sum()) - steps0
        extra = {"compile_s": round(compile_s, 3), "train_wall_s": round(wall, 3),
                 "total_wall_s": round(wall + compile_s, 3), "env_steps": steps,
                 "env_steps_per_s": round(steps / max(wall, 1e-9), 1), "chunks": chunks,
                 "chunk_iterations": self.chunk, "machine": machine()}
        if resume:
            extra.update(resumed_from_chunk=chunks0, chunks_this_session=chunks - chunks0)
        if ckpts is not None:
            extra["checkpoints"] = ckpts.steps()
        self.carry = carry
        done = self._slowest(L)
        extra["on_nonfinite"] = on_nonfinite
        if done < E and not stopped:
            extra.update(stopped_by_time_limit=True, episodes_completed=done)
        if live.all():
            summary = self.write_logs(rec, extra, episodes=max(done, 1) if done < E else None)
        else:
            extra["diverged_learners"] = self._diverged(L)
            summary = self.write_logs(rec, extra, counts=np.asarray(L.episode)[: self.n], diverged=~live)
        if self.resolved["task"]["name"] == "nav":
            self.nav_figure(L.params)
        if stopped:
            d = self._diverged(L)[0]
            raise NonFiniteError(
                f"learner {d['learner']} (setting {d['setting']}, seed index {d['seed_index']}) produced a non-finite "
                f"update in episode {d['episode']}; run stopped, the logs keep every learner's completed episodes in "
                f"{self.dir} (on_nonfinite=drop trains the other learners on)")
        return summary
