"""The signals that stop a training process: Ctrl-C (SIGINT), a scheduler's preemption (SIGTERM)
and a closed terminal (SIGHUP) all mean "stop, keeping what can be kept".

* Outside the chunk loop (compilation, the final logs), each raises ``KeyboardInterrupt`` as SIGINT
  does by default (:class:`StopSignals`), so that SIGTERM and SIGHUP take Ctrl-C's way out.
* Inside it, :class:`wfjax.train.hostloop.Interrupt` lets the running chunk finish and saves.
* The **second** stop signal ends the process at once (:class:`StopSignals` with ``at_once``): a
  thread wakes on Python's signal wakeup fd, which the interpreter's C-level handler writes even
  while the main thread waits inside XLA, prints one line and calls ``os._exit`` with the
  conventional code. No ``KeyboardInterrupt`` is raised for it, so none can land in a garbage
  collector callback (JAX's ``_xla_gc_callback``), where Python prints it as "Exception ignored"
  and drops it.

The conventional exit code of a process stopped by signal N is 128 + N: 130 (SIGINT), 143
(SIGTERM), 129 (SIGHUP).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Callable

STOP = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def exit_code(signum: int | None) -> int:
    """128 + the signal's number (SIGINT when unknown)."""
    return 128 + int(signum or signal.SIGINT)


def name(signum: int | None) -> str:
    return "Ctrl-C" if signum in (None, signal.SIGINT) else signal.Signals(signum).name


class StopSignals:
    """For the lifetime of the context (main thread only; elsewhere it does nothing): SIGINT,
    SIGTERM and SIGHUP raise ``KeyboardInterrupt`` (``first``: the first one received); with
    ``at_once`` (a function returning one line), the second stop signal prints that line and ends
    the process at once with :func:`exit_code` of that signal. Handlers installed inside the
    context (:class:`wfjax.train.hostloop.Interrupt`) take the first signal over;
    :func:`exits_at_once` tells them that the second is taken care of."""

    _active: "StopSignals | None" = None  # the context of this process that exits at once, if any

    def __init__(self, at_once: Callable[[], str] | None = None, stream=None):
        self.at_once, self.stream = at_once, stream
        self.first: int | None = None
        self.count = 0
        self._old: dict = {}
        self._pipe: tuple[int, int] | None = None
        self._old_fd = -1
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is not threading.main_thread():
            return self
        for s in STOP:
            self._old[s] = signal.signal(s, self._raise)
        if self.at_once is not None:
            r, w = os.pipe()
            os.set_blocking(w, False)
            self._pipe = (r, w)
            self._old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
            self._thread = threading.Thread(target=self._watch, args=(r,), name="wfjax-signals", daemon=True)
            self._thread.start()
            StopSignals._active = self
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()
        if self._pipe is not None:
            signal.set_wakeup_fd(self._old_fd)
            os.close(self._pipe[1])  # the watcher reads EOF and ends
            self._thread.join(timeout=5)
            os.close(self._pipe[0])
            self._pipe = None
            StopSignals._active = None

    def _raise(self, signum, frame) -> None:
        self.first = signum if self.first is None else self.first
        raise KeyboardInterrupt

    def _watch(self, fd: int) -> None:
        while True:
            try:
                data = os.read(fd, 64)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum not in STOP:
                    continue
                self.count += 1
                self.first = signum if self.first is None else self.first
                if self.count >= 2:
                    self._exit(signum)

    def _exit(self, signum: int) -> None:
        stream = self.stream or sys.stderr
        try:
            line = self.at_once()
        except Exception as e:  # noqa: BLE001 - the process stops either way
            line = f"interrupted at once ({type(e).__name__} while reading the checkpoints)"
        try:
            print(f"\n{line}", file=stream, flush=True)
        except (OSError, ValueError):
            pass
        os._exit(exit_code(signum))


def exits_at_once() -> bool:
    """A :class:`StopSignals` context of this process ends it at the second stop signal."""
    return StopSignals._active is not None
