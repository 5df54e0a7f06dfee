"""Slow imports started in a background thread (matplotlib and orbax take about a second each on a
small CPU), so that they overlap work that releases the GIL: XLA compiling the training chunk.

``start(name, fn)`` runs ``fn`` once in a daemon thread; ``wait(name)`` joins it (a no-op when it
was never started). A failing preload is silent: the foreground import then raises as usual.
"""

from __future__ import annotations

import threading
from typing import Callable

_threads: dict[str, threading.Thread] = {}
_lock = threading.Lock()


def _quietly(fn: Callable[[], object]) -> None:
    try:
        fn()
    except Exception:  # noqa: BLE001 - reported by the foreground import
        pass


def start(name: str, fn: Callable[[], object]) -> None:
    """Run ``fn`` (an import) in a background thread, once per ``name``."""
    with _lock:
        if name not in _threads:
            _threads[name] = t = threading.Thread(target=_quietly, args=(fn,), name=f"wfjax-preload-{name}",
                                                  daemon=True)
            t.start()


def wait(name: str) -> None:
    """Wait for the preload ``name`` (if one was started) to finish."""
    t = _threads.get(name)
    if t is not None and t is not threading.current_thread():
        t.join()
