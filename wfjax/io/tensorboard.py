"""Live metrics of a training run as TensorBoard event files (``log.tensorboard=true``;
docs/live_metrics.md), written with tensorboardX's event protocol buffers and record checksum (the
optional extra ``wfjax[tensorboard]``), synchronously (:class:`EventFile`).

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
    """tensorboardX's event protocol buffers and record checksum (an ImportError with the one-line
    :data:`MISSING` without it)."""
    try:
        from tensorboardX.proto import event_pb2, summary_pb2
        from tensorboardX.record_writer import masked_crc32c
    except ImportError:
        raise ImportError(MISSING) from None
    return event_pb2, summary_pb2, masked_crc32c


class EventFile:
    """One ``events.out.tfevents.*`` file written synchronously (tensorboardX's protocol buffers and
    TFRecord checksum; its ``SummaryWriter`` hands every event to a background process through a
    queue of ten, which costs more than the chunk's reads here). ``flush`` makes what was added
    visible to TensorBoard; ``close`` also syncs it to disk. ``purge_step``: TensorBoard hides what
    earlier files logged from that step on (a resumed run)."""

    def __init__(self, folder: Path, purge_step: int | None = None):
        import socket

        self.pb, self.summary_pb, self.crc = require()
        folder.mkdir(parents=True, exist_ok=True)
        # TensorBoard reads every file whose name holds "tfevents"; the microseconds keep a resumed
        # session's file apart from the last one's, and name order is time order
        self.path = folder / f"events.out.tfevents.{time.time():.6f}.{socket.gethostname()}.wfjax"
        self.file = open(self.path, "wb")
        self._write(self.pb.Event(wall_time=time.time(), file_version="brain.Event:2"))
        if purge_step is not None:
            self._write(self.pb.Event(wall_time=time.time(), step=purge_step,
                                      session_log=self.pb.SessionLog(status=self.pb.SessionLog.START)))

    def _write(self, event) -> None:
        data = event.SerializeToString()
        header = len(data).to_bytes(8, "little")
        self.file.write(header + self.crc(header).to_bytes(4, "little") + data + self.crc(data).to_bytes(4, "little"))

    def add(self, step: int, scalars: dict[str, float], wall_time: float | None = None) -> None:
        """One event at ``step`` holding every tag → value of ``scalars``."""
        values = [self.summary_pb.Summary.Value(tag=k, simple_value=float(v)) for k, v in scalars.items()]
        self._write(self.pb.Event(wall_time=time.time() if wall_time is None else wall_time, step=int(step),
                                  summary=self.summary_pb.Summary(value=values)))

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        import os

        self.file.flush()
        os.fsync(self.file.fileno())
        self.file.close()


def episode_scalars(returns: np.ndarray, lengths: np.ndarray, outcomes: np.ndarray,
                    outcome_codes: Sequence[int]) -> dict[str, np.ndarray]:
    """The per-episode tags over a group of learners: (learners, episodes) arrays in, one value per
    episode (column) out."""
    out = {"return/mean": returns.mean(0), "return/min": returns.min(0), "return/max": returns.max(0),
           "length/mean": lengths.mean(0)}
    for c in outcome_codes:
        out[f"outcome/{OUTCOME_NAMES[c]}"] = (outcomes == c).mean(0)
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
        window(carry, 0)  # compiles the read before the loop's clock starts
        self.last = (self.clock(), int(ep.sum()), int(steps))
        self.files = None
        if write:
            # on resume, TensorBoard drops what an earlier session logged past the checkpoint resumed from
            self.files = [EventFile(Path(run_dir) / sub, self.next + 1 if self.next else None) for sub, _ in groups]

    @staticmethod
    def _slowest(ep: np.ndarray, live: np.ndarray) -> int:
        return int(ep[live].min() if live.any() else ep.min())

    def after_chunk(self, state) -> None:
        ep, live, steps = self.counters(state.carry)
        done = min(self._slowest(ep, live), self.episodes)
        now = time.time()
        while self.next < done:
            lo = min(self.next, self.episodes - self.width)
            hi = min(done, lo + self.width)
            r, ln, oc = (a[:, self.next - lo:hi - lo] for a in self.window(state.carry, lo))
            for g, (_, idx) in enumerate(self.groups):
                idx = idx[live[idx]]
                if len(idx) and self.files is not None:
                    cols = episode_scalars(r[idx], ln[idx], oc[idx], self.codes)
                    for j, e in enumerate(range(self.next, hi)):
                        self.files[g].add(e + 1, {k: v[j] for k, v in cols.items()}, now)
            self.next = hi
        if self.files is None:
            return
        t, total_ep, total_steps = self.clock(), int(ep.sum()), int(steps)
        dt = max(t - self.last[0], 1e-9)
        self.files[0].add(done, {"speed/episodes_per_s": (total_ep - self.last[1]) / dt,
                                 "speed/control_steps_per_s": (total_steps - self.last[2]) / dt}, now)
        self.last = (t, total_ep, total_steps)
        tau = self.taus(ep)
        for g, (_, idx) in enumerate(self.groups):
            idx = idx[live[idx]]
            if len(idx):
                self.files[g].add(done, {"temperature/mean": tau[idx].mean(), "temperature/min": tau[idx].min(),
                                         "temperature/max": tau[idx].max()}, now)
            self.files[g].flush()

    def close(self) -> None:
        if self.files is not None:
            for f in self.files:
                f.close()
            self.files = None


def read_scalars(path) -> dict[str, dict[int, float]]:
    """tag → {step: value} of the scalar events of every ``events.out.tfevents.*`` file directly in
    ``path``, later files and later events overriding earlier ones. The TFRecord framing is read by
    hand (length, its masked CRC-32C, the record, its masked CRC-32C) and both checksums are checked
    (a ValueError naming the file and offset otherwise)."""
    event_pb2, _, crc = require()
    out: dict[str, dict[int, float]] = {}
    for f in sorted(Path(path).glob("events.out.tfevents.*")):
        data, pos = f.read_bytes(), 0
        while pos + 12 <= len(data):
            header, n = data[pos:pos + 8], int.from_bytes(data[pos:pos + 8], "little")
            record = data[pos + 12:pos + 12 + n]
            if crc(header) != int.from_bytes(data[pos + 8:pos + 12], "little") or \
                    crc(record) != int.from_bytes(data[pos + 12 + n:pos + 16 + n], "little"):
                raise ValueError(f"{f}: bad TFRecord checksum at byte {pos}")
            ev = event_pb2.Event.FromString(record)
            pos += 16 + n
            for v in ev.summary.value:
                out.setdefault(v.tag, {})[int(ev.step)] = float(v.simple_value)
    return out
