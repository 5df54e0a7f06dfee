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
from .envs.base import OUTCOME_NAMES
from .learner import SWEEPABLE, Hyper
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


def write_table(path: Path, values: np.ndarray, fmt: str) -> None:
    """Episode × learner table (the transpose of the (learners, episodes) array)."""
    header = "episode," + ",".join(f"learner{s}" for s in range(values.shape[0]))
    rows = [f"{e + 1}," + ",".join(fmt % v for v in values[:, e]) for e in range(values.shape[1])]
    atomic_write(path, header + "\n" + "\n".join(rows) + "\n")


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

    def write_logs(self, rec, summary_extra: dict, episodes: int | None = None) -> dict:
        """Write the per-episode tables, summary and curve (the first ``episodes`` episodes if given)."""
        returns = sharding.to_host(rec.returns)[: self.n, :episodes]
        lengths = sharding.to_host(rec.lengths)[: self.n, :episodes]
        outcomes = sharding.to_host(rec.outcomes)[: self.n, :episodes]
        if len(self.settings) > 1 or self.resolved.get("sweep"):
            sweep.write_outputs(self.dir, self.settings, self.seeds, returns, lengths, outcomes, atomic_write)
        write_table(self.dir / "returns.csv", returns, "%.6g")
        write_table(self.dir / "lengths.csv", lengths, "%d")
        write_table(self.dir / "outcomes.csv", outcomes, "%d")
        summary = metrics.summarize(returns, lengths, outcomes)
        summary.update(summary_extra)
        summary["outcome_codes"] = dict(enumerate(OUTCOME_NAMES))
        atomic_write(self.dir / "summary.json", json.dumps(summary, indent=1, default=float))
        r = self.resolved
        plotting.learning_curve(returns, self.dir / "curve.png",
                                f"{r['method']['name']} on {r['task']['name']} ({self.n} learners)")
        return summary

    def greedy_rollouts(self, params, max_steps: int | None = None, tau: float | None = None, key=None):
        """Greedy (or Boltzmann at ``tau``) episodes of every learner's parameters, vmapped."""
        from .batching import microbatched
        from .evaluation import make_rollout

        steps = max_steps or self.env.max_steps
        roll = make_rollout(self.env, self.aset, steps, tau)
        roll = jax.jit(microbatched(jax.vmap(roll), self.trainer.loop.microbatch))
        keys = learner_keys(self.resolved["seed"] + 7919, self.n) if key is None else key
        return jax.tree.map(np.asarray, roll(params, keys))[:4]

    def nav_figure(self, params, max_steps: int = 2000):
        params = jax.tree.map(lambda a: np.asarray(a)[: self.n], params)
        ret, steps, outcome, xs = self.greedy_rollouts(params, max_steps)
        paths = [xs[s, : int(steps[s]) + 1] for s in range(self.n)]
        ok = int((outcome == 2).sum())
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
              resume: bool = False, time_limit: float | None = None) -> dict:
        """Train to the end; returns the summary. ``on_chunk(carry, chunks_done)`` is called after
        every chunk (``chunks_done`` counts from the start of the run, resumed or not).

        ``checkpoint`` ({"every_episodes": N, "every_chunks": M, "keep": K}; None: no checkpoints)
        saves the carry to ``checkpoints/`` at chunk boundaries whenever the slowest learner has
        passed another multiple of N episodes (or every M chunks), at the end, and on Ctrl-C: the
        first Ctrl-C finishes the running chunk, saves and raises :class:`TrainingInterrupted`; a
        second one stops at once (the last checkpoint stays). ``resume`` continues from the latest
        readable checkpoint of this run folder (results identical to an uninterrupted run).
        ``time_limit`` (seconds of training): stop at the first chunk boundary past it; the logs
        then hold the episodes every learner has completed (``stopped_by_time_limit`` in the summary)."""
        import signal
        import sys
        import threading

        from .checkpoint import TrainingInterrupted

        ckpt = dict(checkpoint) if checkpoint is not None else None
        ckpts = None
        chunks = 0
        if ckpt is not None or resume:
            keep = (ckpt or {}).get("keep", 3)
            ckpts = self.checkpoints(keep=keep, create=not resume)
        if resume:
            if carry is not None:
                raise ValueError("train: pass either carry or resume=True, not both")
            carry, meta, chunks = self.restore(checkpoints=ckpts)
            print(f"resuming {self.dir} from checkpoint step {chunks} (chunk {chunks}, "
                  f"{meta['episodes_min']}/{self.loop.episodes} episodes done by every learner)", file=sys.stderr)
        self.write_start()
        carry = self.init() if carry is None else carry
        E = self.loop.episodes
        finished = (np.asarray(carry[0].bad_episode) >= 0).any() or (np.asarray(carry[0].episode) >= E).all()
        compiled, compile_s = (None, 0.0) if finished else self.compile(carry)  # resumed a finished run
        every_eps = int((ckpt or {}).get("every_episodes") or 0)
        every_chunks = int((ckpt or {}).get("every_chunks") or 0)
        chunks0 = chunks
        ep0 = int(sharding.to_host(carry[0].episode)[: self.n].min())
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
            L = carry[0]
            ep, bad = np.asarray(L.episode), np.asarray(L.bad_episode)
            while not ((bad >= 0).any() or (ep >= E).all()):
                at_boundary = False
                carry = compiled(carry)
                chunks += 1
                at_boundary = True
                L, rec = carry
                ep = np.asarray(L.episode)
                bad = np.asarray(L.bad_episode)
                lo = int(ep[: self.n].min())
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
        if ckpts is not None:
            save("nonfinite" if (np.asarray(L.bad_episode) >= 0).any() else "final")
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
        done = int(np.asarray(L.episode)[: self.n].min())
        if done < E and not (np.asarray(L.bad_episode) >= 0).any():
            extra.update(stopped_by_time_limit=True, episodes_completed=done)
        summary = self.write_logs(rec, extra, episodes=max(done, 1) if done < E else None)
        if self.resolved["task"]["name"] == "nav":
            self.nav_figure(L.params)
        bad = np.asarray(L.bad_episode)
        if (bad >= 0).any():
            s = int(np.argmax(bad >= 0))
            row = self.learner_table()[s]
            raise NonFiniteError(
                f"learner {s} (setting {row['setting']}, seed index {row['seed_index']}) produced a non-finite "
                f"update in episode {int(bad[s]) + 1}; "
                f"run stopped, logs up to then are in {self.dir}")
        return summary
