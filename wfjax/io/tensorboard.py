"""Live metrics of a training run as TensorBoard event files (``log.tensorboard=true``;
docs/live_metrics.md), written with tensorboardX (the optional extra ``wfjax[tensorboard]``).

At every chunk boundary the episodes that every learner has completed since the last boundary are
logged, one step per episode (the x-axis is the episode, as in ``returns.csv`` and ``curve.png``):

    return/mean, return/min, return/max   over the learners (that did not diverge), per episode
    length/mean                           control steps per episode, mean over the learners
    outcome/<name>                        fraction of the learners whose episode ended so (the task's
                                          outcomes: success only for a task with a goal state)

and, at the step of the slowest learner's episodes,

    speed/episodes_per_s, speed/control_steps_per_s   over the last chunk, all learners together
    temperature/mean, /min, /max          the Boltzmann temperature τ = τ0·exp(−δτ·N_eps) (eq. 18)
                                          of the learners at their current episode

into ``<run dir>/events.out.tfevents.*``; a sweep writes the same tags per setting into
``<run dir>/settings/<setting>/`` (``tensorboard --logdir runs/`` then overlays the settings).
The numbers come from the carry through two small device-to-host reads per chunk (the counters
the other hooks share, and a window of the episode tables): nothing here changes what is trained.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..envs.base import OUTCOME_NAMES

MISSING = "log.tensorboard=true needs tensorboardX: pip install 'wfjax[tensorboard]' (or pip install tensorboardX)"


def require():
    """tensorboardX's ``SummaryWriter`` (an ImportError with the one-line :data:`MISSING` without it)."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        raise ImportError(MISSING) from None
    return SummaryWriter


def episode_scalars(returns: np.ndarray, lengths: np.ndarray, outcomes: np.ndarray,
                    outcome_codes: Sequence[int]) -> dict[str, float]:
    """The per-episode tags of one episode over a group of learners (1-D arrays, one value per learner)."""
    out = {"return/mean": float(np.mean(returns)), "return/min": float(np.min(returns)),
           "return/max": float(np.max(returns)), "length/mean": float(np.mean(lengths))}
    for c in outcome_codes:
        out[f"outcome/{OUTCOME_NAMES[c]}"] = float(np.mean(outcomes == c))
    return out


def setting_folder(label: str) -> str:
    """A setting's label (``alpha0=0.3 tau0=0.1``) as one folder name (``alpha0=0.3,tau0=0.1``)."""
    return label.replace(" ", ",").replace("/", "_")


class LiveLog:
    """A host-loop hook (the interface of :class:`wfjax.train.hostloop.Hook`) writing the tags above.

    ``counters(carry)`` = (episodes done per learner, live mask per learner, total control steps);
    ``window(carry, lo)`` = (returns, lengths, outcomes), each (learners, ``width``), of episodes
    ``lo .. lo + width − 1`` (0-based); ``taus(episodes)`` the temperature per learner; ``groups``:
    (folder relative to ``run_dir``, "" for the run folder itself; learner indices). ``write``
    false (processes other than the first): the reads (collectives) still run, nothing is written.
    """

    def __init__(self, run_dir: Path, episodes: int, width: int, counters: Callable, window: Callable,
                 taus: Callable, groups: list[tuple[str, np.ndarray]], outcome_codes: Sequence[int], carry: Any,
                 write: bool = True, clock: Callable[[], float] = time.perf_counter):
        self.episodes, self.width = episodes, min(width, episodes)
        self.counters, self.window, self.taus = counters, window, taus
        self.groups, self.codes, self.clock = groups, tuple(outcome_codes), clock
        ep, live, steps = counters(carry)
        self.next = self._slowest(ep, live)  # 0-based index of the next episode to log
        self.last = (self.clock(), int(ep.sum()), int(steps))
        self.writers = None
        if write:
            writer = require()
            # purge_step: on resume, drop what an earlier session logged past the checkpoint resumed from
            self.writers = [writer(str(Path(run_dir) / sub), purge_step=self.next + 1 if self.next else None,
                                   flush_secs=3600) for sub, _ in groups]

    @staticmethod
    def _slowest(ep: np.ndarray, live: np.ndarray) -> int:
        return int(ep[live].min() if live.any() else ep.min())

    def _add(self, scalars: dict[str, float], step: int, g: int) -> None:
        if self.writers is not None:
            for tag, v in scalars.items():
                self.writers[g].add_scalar(tag, v, step)

    def after_chunk(self, state) -> None:
        ep, live, steps = self.counters(state.carry)
        done = min(self._slowest(ep, live), self.episodes)
        while self.next < done:
            lo = min(self.next, self.episodes - self.width)
            r, ln, oc = self.window(state.carry, lo)
            hi = min(done, lo + self.width)
            for e in range(self.next, hi):
                for g, (_, idx) in enumerate(self.groups):
                    idx = idx[live[idx]]
                    if len(idx):
                        self._add(episode_scalars(r[idx, e - lo], ln[idx, e - lo], oc[idx, e - lo], self.codes), e + 1, g)
            self.next = hi
        now, total_ep, total_steps = self.clock(), int(ep.sum()), int(steps)
        dt = max(now - self.last[0], 1e-9)
        self._add({"speed/episodes_per_s": (total_ep - self.last[1]) / dt,
                   "speed/control_steps_per_s": (total_steps - self.last[2]) / dt}, done, 0)
        self.last = (now, total_ep, total_steps)
        tau = self.taus(ep)
        for g, (_, idx) in enumerate(self.groups):
            idx = idx[live[idx]]
            if len(idx):
                self._add({"temperature/mean": float(tau[idx].mean()), "temperature/min": float(tau[idx].min()),
                           "temperature/max": float(tau[idx].max())}, done, g)
        if self.writers is not None:
            for w in self.writers:
                w.flush()

    def close(self) -> None:
        if self.writers is not None:
            for w in self.writers:
                w.close()
            self.writers = None


def read_scalars(path) -> dict[str, dict[int, float]]:
    """tag → {step: value} of the scalar events of every ``events.out.tfevents.*`` file directly in
    ``path`` (the TFRecord framing read by hand: length, its CRC, the record, its CRC), later files
    and later events overriding earlier ones."""
    from tensorboardX.proto import event_pb2

    out: dict[str, dict[int, float]] = {}
    for f in sorted(Path(path).glob("events.out.tfevents.*")):
        data, pos = f.read_bytes(), 0
        while pos + 12 <= len(data):
            n = int.from_bytes(data[pos:pos + 8], "little")
            ev = event_pb2.Event.FromString(data[pos + 12:pos + 12 + n])
            pos += 12 + n + 4
            for v in ev.summary.value:
                out.setdefault(v.tag, {})[int(ev.step)] = float(v.simple_value)
    return out
