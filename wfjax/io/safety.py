"""Failures of the environment a command runs in, each as one line: an OSError on the run folder,
a cache or an output (a full disk, a read-only folder, a name too long), a JAX backend that cannot
start (``JAX_PLATFORMS``), and a reader of stdout that went away (``| head``)."""

from __future__ import annotations

import os
import sys


def os_error_line(e: OSError, what: str = "") -> str:
    """``cannot <what> <path>: <cause>`` (the cause in the OS's words: "No space left on device",
    "Read-only file system", "File name too long", ...)."""
    cause = e.strerror or type(e).__name__
    path = e.filename if e.filename is not None else ""
    if e.filename2 is not None:
        path = f"{path} -> {e.filename2}"
    doing = f"cannot {what} " if what else ""
    return f"{doing}{path}: {cause}" if path else f"{doing.strip() or type(e).__name__}: {cause}"


def backend_problem() -> str | None:
    """None when JAX's backend starts, else one line naming ``JAX_PLATFORMS`` and why it does not."""
    import jax

    try:
        jax.devices()
    except Exception as e:  # noqa: BLE001 - RuntimeError, or an AssertionError for a missing plugin
        text = (str(e).strip().splitlines() or [""])[0]
        text = text.split(" (set JAX_PLATFORMS=")[0].rstrip(". ") or type(e).__name__
        plats = os.environ.get("JAX_PLATFORMS")
        where = f"JAX_PLATFORMS={plats!r}" if plats else "JAX"
        return (f"{where}: the backend cannot start ({text}); use JAX_PLATFORMS=cpu or unset it to take any "
                "available one")
    return None


def quiet_broken_pipe(fn) -> int:
    """``fn()``; if its stdout's reader went away (``train.py | head``), the rest of the output is
    dropped without a traceback and the exit code is 0: the command's work is done and written."""
    try:
        return fn()
    except BrokenPipeError:
        try:  # the interpreter's flush of sys.stdout at exit must not fail again
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            sys.stdout = open(os.devnull, "w")
        return 0
