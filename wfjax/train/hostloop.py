"""The host loop of a training run: call the compiled chunk until the run is finished, and at every
chunk boundary hand the carry to a list of small hooks (progress bar, checkpoint cadence, a
callback, Ctrl-C, time limit, the notice of learners dropped after a non-finite update). A hook
returns None to go on or a reason to stop ("interrupt", "time_limit"); :func:`run_chunks` returns
that reason, or "finished". Nothing here knows what a learner is: the hooks get the numbers they
show or test from functions of the carry that :mod:`wfjax.cli.run` passes in.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable


def _one_process(flag: bool, any_process: bool = False) -> bool:
    """:attr:`LoopState.agree` of a run in one process: its own flag."""
    return bool(flag)


@dataclass
class LoopState:
    """The host loop's state: the carry, the chunks done since the run started (resumed or not),
    whether ``carry`` is a whole chunk's result (False while a chunk runs: the carry passed in
    is donated) and when the loop started (``time.perf_counter``). ``agree(flag, any_process=False)``:
    the flag every process of a multi-process run acts on (process 0's, or whether any process's is
    set; :func:`wfjax.train.sharding.agree`), for the hooks' decisions that depend on this host (the
    wall clock, Ctrl-C)."""

    carry: Any
    chunks: int = 0
    at_boundary: bool = True
    t0: float = 0.0
    agree: Callable[..., bool] = _one_process
    signal: int | None = None  # the stop signal that ended the loop ("interrupt"; None: SIGINT or unknown)

    def elapsed(self) -> float:
        """Seconds since :func:`run_chunks` started."""
        return time.perf_counter() - self.t0


class Hook:
    """Called at every chunk boundary; ``close`` when the loop ends, however it ends."""

    def after_chunk(self, state: LoopState) -> str | None:
        return None

    def close(self) -> None:
        pass


def run_chunks(step: Callable, state: LoopState, finished: Callable[[Any], bool], hooks: list[Hook]) -> str:
    """``state.carry = step(state.carry)`` until ``finished(state.carry)`` or a hook (called in
    order after every chunk) returns a reason to stop; returns the reason ("finished" at the
    end). With an :class:`Interrupt` among the hooks, its SIGINT handler is installed for the
    loop, and a KeyboardInterrupt raised at a chunk boundary that is not a second Ctrl-C (a
    hook's, say) is the reason "interrupt" too; any other KeyboardInterrupt propagates,
    ``state.at_boundary`` telling whether ``state.carry`` is still whole."""
    interrupt = next((h for h in hooks if isinstance(h, Interrupt)), None)
    state.t0 = time.perf_counter()
    try:
        with interrupt if interrupt is not None else contextlib.nullcontext():
            while not finished(state.carry):
                state.at_boundary = False
                state.carry = step(state.carry)
                state.chunks += 1
                state.at_boundary = True
                for hook in hooks:
                    reason = hook.after_chunk(state)
                    if reason is not None:
                        return reason
        return "finished"
    except KeyboardInterrupt:
        if interrupt is None or not interrupt.graceful(state):
            raise
        return "interrupt"
    finally:
        for hook in hooks:
            hook.close()


class Saver:
    """Saves the carry as checkpoint step ``chunks`` (:class:`wfjax.io.checkpoint.Checkpoints`), at
    most once per step; ``step`` is the last step saved or found (None: none yet)."""

    def __init__(self, checkpoints, meta: Callable[[Any, int, str], dict], step: int | None = None):
        self.checkpoints, self.meta, self.step = checkpoints, meta, step

    def save(self, carry, chunks: int, reason: str) -> None:
        if self.step == chunks:
            return
        self.checkpoints.save(chunks, carry, self.meta(carry, chunks, reason))
        self.step = chunks


class CheckpointCadence(Hook):
    """Periodic checkpoints ("periodic") while the slowest learner has not finished: one is due
    whenever ``slowest(carry)`` (episodes) has passed another multiple of ``every_episodes``, else
    (with ``every_episodes`` 0) every ``every_chunks`` chunks; 0 and 0: none. A due checkpoint waits
    for the first chunk boundary at least ``min_interval_s`` seconds (``clock``) after the last
    periodic one or the hook's creation, so that short runs do not spend their time saving."""

    def __init__(self, saver: Saver, every_episodes: int, every_chunks: int, episodes: int,
                 slowest: Callable[[Any], int], start_episode: int, min_interval_s: float = 0.0,
                 clock: Callable[[], float] = time.monotonic):
        self.saver, self.every_eps, self.every_chunks = saver, every_episodes, every_chunks
        self.episodes, self.slowest = episodes, slowest
        self.next_ep = (start_episode // every_episodes + 1) * every_episodes if every_episodes else None
        self.min_interval, self.clock, self.last, self.due = min_interval_s, clock, clock(), False

    def after_chunk(self, state: LoopState) -> None:
        lo = self.slowest(state.carry)
        if lo >= self.episodes:
            return
        if self.every_eps and lo >= self.next_ep:
            self.due, self.next_ep = True, (lo // self.every_eps + 1) * self.every_eps
        elif self.every_chunks and state.chunks % self.every_chunks == 0:
            self.due = True
        if self.due and state.agree(self.clock() - self.last >= self.min_interval):
            self.saver.save(state.carry, state.chunks, "periodic")
            self.due, self.last = False, self.clock()


class Progress(Hook):
    """A tqdm bar of the episodes done by the slowest learner, with env steps/s and the mean
    recent return; ``stats(carry)`` = (episodes, total env steps, mean recent return). Its fields
    are explained once, in a line before the first update. When ``stream`` (stderr) is not a
    terminal (a log file, a pipe), one plain line every ``plain_every_s`` seconds (0: every chunk)
    and one at the end replace the bar's carriage-return updates. ``show`` false: the stats are
    still taken (with several processes a collective) but nothing is shown."""

    UNITS = {"ep": "episodes done by the slowest learner", "steps": "control steps taken by the slowest learner"}

    def __init__(self, total: int, desc: str, stats: Callable[[Any], tuple[int, int, float]], carry,
                 show: bool = True, plain_every_s: float = 10.0, stream=None,
                 clock: Callable[[], float] = time.monotonic, unit: str = "ep"):
        self.stats, self.total, self.desc, self.show, self.unit = stats, total, desc, show, unit
        self.stream = sys.stderr if stream is None else stream
        self.plain = show and not _is_terminal(self.stream)
        self.every, self.clock = plain_every_s, clock
        self.done, self.steps0, _ = stats(carry)
        self.t0 = self.last = clock()
        self.line = None  # the last plain line's numbers not printed yet
        if show:
            print(f"{desc}: {unit} = {self.UNITS[unit]} (of {total}); steps_s = control steps per "
                  "second, all learners together; ret = mean return of the last finished episode per learner",
                  file=self.stream, flush=True)
        self.bar = None
        if not self.plain:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=self.done, desc=desc, unit=unit, dynamic_ncols=True,
                            disable=not show, file=self.stream)

    def after_chunk(self, state: LoopState) -> None:
        done, steps, recent = self.stats(state.carry)
        rate = (steps - self.steps0) / max(state.elapsed(), 1e-9)
        if self.bar is not None:
            self.bar.update(done - self.done)
            self.bar.set_postfix(steps_s=f"{rate:.3g}", ret=f"{recent:.3g}")
        self.done = done
        if self.plain:
            self.line = (done, rate, recent)
            now = self.clock()
            if now - self.last >= self.every:
                self._print(now)

    def _print(self, now: float) -> None:
        done, rate, recent = self.line
        print(f"{self.desc}: {self.unit} {done}/{self.total} ({100 * done / max(self.total, 1):.0f}%), "
              f"{now - self.t0:.0f} s, steps_s {rate:.3g}, ret {recent:.3g}", file=self.stream, flush=True)
        self.last, self.line = now, None

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.plain and self.line is not None:
            self._print(self.clock())


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


class OnChunk(Hook):
    """``fn(carry, chunks)`` after every chunk (``chunks`` counts from the start of the run)."""

    def __init__(self, fn: Callable[[Any, int], Any]):
        self.fn = fn

    def after_chunk(self, state: LoopState) -> None:
        self.fn(state.carry, state.chunks)


class DropNotice(Hook):
    """One warning per chunk in which learners were dropped after a non-finite update
    (``on_nonfinite=drop``): ``dropped(carry)`` is the set of dropped learners, ``describe(carry,
    learners)`` the first new one's {learner, setting, seed_index, episode}; ``warn(line)`` shows it
    (default: stderr; with several processes, process 0's)."""

    def __init__(self, dropped: Callable[[Any], set], describe: Callable[[Any, list], dict], carry,
                 warn: Callable[[str], None] = lambda line: print(line, file=sys.stderr)):
        self.dropped, self.describe, self.warn = dropped, describe, warn
        self.seen = dropped(carry)

    def after_chunk(self, state: LoopState) -> None:
        new = sorted(self.dropped(state.carry) - self.seen)
        if not new:
            return
        self.seen.update(new)
        d = self.describe(state.carry, new)
        self.warn(f"warning: {len(new)} learner(s) dropped after a non-finite update (first: learner "
                  f"{d['learner']}, setting {d['setting']}, seed index {d['seed_index']}, episode "
                  f"{d['episode']}); the others train on (on_nonfinite=drop)")


class Interrupt(Hook):
    """Ctrl-C (SIGINT), SIGTERM (a scheduler's preemption) or SIGHUP (a closed terminal) while the
    loop runs: the first one prints ``notice``, lets the running chunk finish and stops the loop at
    its boundary ("interrupt", ``state.signal`` the signal); a second one raises KeyboardInterrupt
    at once (``forced``), unless the process ends itself at once on it
    (:func:`wfjax.train.signals.exits_at_once`, the training command). With several processes, a
    stop signal that reached any of them stops all of them at the same boundary. The handlers are
    installed only in the main thread (elsewhere only a KeyboardInterrupt raised at a boundary stops
    the loop gracefully)."""

    def __init__(self, notice: str):
        self.notice = notice
        self.requested = self.forced = False
        self.signum: int | None = None
        self._old: dict = {}

    def __enter__(self) -> "Interrupt":
        from .signals import STOP

        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._on_sigint) for s in STOP}
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}

    def _on_sigint(self, signum, frame) -> None:
        from .signals import exits_at_once, name

        if self.requested:
            if exits_at_once():
                return  # the process's signal watcher ends it (no exception inside a gc callback)
            self.forced = True
            raise KeyboardInterrupt
        self.requested, self.signum = True, signum
        text = self.notice if signum == signal.SIGINT else self.notice.replace("interrupt:", f"{name(signum)}:", 1)
        print(text, file=sys.stderr)

    def graceful(self, state: LoopState) -> bool:
        """A KeyboardInterrupt now leaves a whole carry to save (at a boundary, not a second Ctrl-C)."""
        state.signal = self.signum
        return state.at_boundary and not self.forced

    def after_chunk(self, state: LoopState) -> str | None:
        if state.agree(self.requested, any_process=True):
            state.signal = self.signum
            return "interrupt"
        return None


class TimeLimit(Hook):
    """Stop ("time_limit") at the first chunk boundary past ``seconds`` of the loop."""

    def __init__(self, seconds: float):
        self.seconds = seconds

    def after_chunk(self, state: LoopState) -> str | None:
        return "time_limit" if state.agree(state.elapsed() > self.seconds) else None
