"""A batch of learners, with no run folder: the layer between a validated configuration and a
training run. A :class:`Batch` is built from a :class:`wfjax.cli.config.Config` (the settings parsed
and the env and action set built once) and holds the trainer, the learner table of the sweep × seeds,
the device mesh and padding; it can measure (:meth:`Batch.carry_shapes`, :meth:`Batch.check_memory`),
:meth:`Batch.init`, :meth:`Batch.compile` and :meth:`Batch.run` its chunks to the end, writing
nothing. :class:`wfjax.cli.run.Run` adds the run folder (files, lock, checkpoints, hooks, figures).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import platform
import time
from pathlib import Path
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..core import nac
from ..core.learner import SWEEPABLE, Hyper
from ..core.schema import ConfigError
from . import hostloop, sharding
from .trainer import Trainer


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


class Batch:
    """The learners of one configuration as one batch (learner = setting·seeds + seed; see the module
    docstring). ``config``: a :class:`wfjax.cli.config.Config` (anything with its attributes ``env``,
    ``aset``, ``learner``, ``loop``, ``run``, ``settings``, ``resolved``)."""

    def __init__(self, config):
        self.config = c = config
        self.env, self.aset, self.lcfg, self.loop = c.env, c.aset, c.learner, c.loop
        self.trainer = Trainer(self.env, self.aset, self.lcfg, self.loop)
        self.chunk = c.run.chunk
        self.seeds = c.run.seeds
        self.settings = list(c.settings)
        self.n = len(self.settings) * self.seeds  # real learners (setting-major: setting·seeds + seed)
        self.mesh, self.n_padded = sharding.learner_mesh(self.n, c.run.devices, c.run.pad)
        # written to config.yaml (with the CPU devices the run trains on, which resume and evaluation
        # reuse by default, so that they compute bitwise as the run did); its hash tags the checkpoints
        cpu_devices = sharding.cpu_devices_of(self.mesh)
        self.resolved = {**c.resolved, "cpu_devices": cpu_devices}
        if self.env.capabilities.physics_engine:  # one C MuJoCo Batch per CPU device of this process
            self.env.share_cores(sharding.local_devices(self.mesh) if cpu_devices else 1)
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
        nh = nac.Hyper(*(jax.ShapeDtypeStruct((n,), jnp.float32) for _ in nac.HYPER)) if self.aset.refines else None
        return jax.eval_shape(jax.vmap(trainer.init_learner), keys, hyp, jax.ShapeDtypeStruct((n,), jnp.bool_), nh)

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
            raise ConfigError(
                f"{self.n} learners do not fit: the training carry needs about {gib(need / ndev)}{where} "
                f"({per:,} bytes per learner, {self.loop.episodes} episodes of logs) but only {gib(free)} of {what} "
                f"is left; use fewer seeds/settings or episodes, or more devices")
        return need

    def check_compiled_memory(self, compiled) -> None:
        """Refuse (one-line ConfigError) a compiled chunk whose peak (:func:`wfjax.train.memory.compiled_peak`:
        the carry plus XLA's scratch, which grows with the batch and the basis set) exceeds the memory
        available to each device, before it runs."""
        from .memory import compiled_peak

        peak, (free, what) = compiled_peak(compiled), available_memory(self.mesh)
        if peak is not None and free is not None and peak > free:
            raise ConfigError(
                f"{self.n} learners with {self.aset.net.size} basis units do not fit: the compiled chunk needs about "
                f"{gib(peak)} per device (carry and XLA's scratch) but only {gib(free)} of {what} is left; use fewer "
                "seeds/settings, episodes or basis units, or more devices")

    def method_values(self) -> dict[str, float]:
        """The method's per-learner values (``method=nac``: :data:`wfjax.core.nac.HYPER`, which
        ``sweep.method.<key>`` may vary) by their sweep names ``method.<key>``; {} for the other methods."""
        return {f"method.{k}": getattr(self.aset, k) for k in nac.HYPER} if self.aset.refines else {}

    def learner_table(self) -> list[dict]:
        """Learner index → (setting, seed index, hyper-parameters)."""
        base = {**self.lcfg.schedule(), **self.method_values()}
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
        nh = nac.Hyper(*(jnp.asarray([r[f"method.{k}"] for r in rows], jnp.float32) for k in nac.HYPER)) \
            if self.aset.refines else None
        init = jax.jit(jax.vmap(self.trainer.init_learner), out_shardings=sharding.spec(self.mesh))
        return init(keys, hyp, padding, nh)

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

    def extend(self, carry):
        """``carry`` of this run before it was extended (``resume=DIR episodes=N``: episode buffers
        shorter than the run's E) with buffers of E episodes, zero beyond the old ones, and its
        padding learners finished again (episode E); its real learners go on where they stopped, as
        in a run trained for E episodes from the start. A carry of E episodes is returned as it is."""
        L, rec = carry
        E, old = self.loop.episodes, rec.returns.shape[1]
        if old == E:
            return carry
        grow = lambda a: np.pad(sharding.to_host(a), ((0, 0), (0, E - old)) + ((0, 0),) * (a.ndim - 2))  # noqa: E731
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

    def _finished(self, L) -> np.ndarray:
        """Real learners that trained to the end: all their episodes, or their ``env_steps`` budget."""
        ep, _, steps = self._counters(L)
        budget = self.loop.env_steps
        return (ep >= self.loop.episodes) | (False if budget is None else steps >= budget)

    def _done(self, L, on_nonfinite: str) -> bool:
        """Training is over: every learner finished (or, with "drop", finished or diverged); with
        "stop", also as soon as any learner diverged."""
        fin, live = self._finished(L), self._live(L)
        if on_nonfinite == "stop":
            return bool((~live).any() or fin.all())
        return bool((fin | ~live).all())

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

    def _progress_steps(self, carry) -> tuple[int, int, float]:
        """:meth:`_progress_stats` with the control steps of the slowest learner in place of its
        episodes (a run with an ``env_steps`` budget)."""
        _, total, recent = self._progress_stats(carry)
        steps, live = self._counters(carry[0])[2], self._live(carry[0])
        return int(min(steps[live].min() if live.any() else steps.min(), self.loop.env_steps)), total, recent

    def run(self, carry=None, hooks: Sequence = (), on_nonfinite: str = "stop") -> hostloop.LoopState:
        """Train ``carry`` (default :meth:`init`) to the end (every learner finished; with
        ``on_nonfinite="stop"`` also the first non-finite update), one compiled chunk at a time,
        ``hooks`` (:mod:`wfjax.train.hostloop`) after each; returns the loop's final state (its
        ``carry``, ``chunks``). Nothing is written."""
        state = hostloop.LoopState(self.init() if carry is None else carry, agree=sharding.agree)
        finished = lambda c: self._done(c[0], on_nonfinite)  # noqa: E731
        if not finished(state.carry):
            compiled, _ = self.compile(state.carry)
            hostloop.run_chunks(compiled, state, finished, list(hooks))
        return state
