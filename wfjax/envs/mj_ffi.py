"""Build and register the XLA FFI handler of the C MuJoCo engine (``mj_ffi.cc``).

The handler runs a control step of the whole batch inside XLA's CPU runtime, without Python, where
the ``pure_callback`` path adds its callback machinery to every control step
(``benchmarks/ffi_vs_callback.py``; results are bit-identical between the two, tested). It is compiled once
per source / JAX / MuJoCo version with the system's C++ compiler against the XLA FFI headers that
jaxlib ships (``jax.ffi.include_dir()``) and the ``libmujoco`` of the installed wheel, into
``$WFJAX_CACHE`` (default ``$XDG_CACHE_HOME/wfjax``, i.e. ``~/.cache/wfjax``, beside JAX's
compilation cache); the build takes about 10 s and says so in one line. Without a compiler the
engine falls back to the callback (one warning line). ``WFJAX_MJ_FFI=0`` forces the callback.

A cached library is loaded only when its SHA-256 matches the one recorded beside it
(``<library>.sha256``, written after the build loaded in a child process): a truncated or altered
file, which ``dlopen`` could map and crash on (SIGBUS, SIGSEGV), is rebuilt instead, with one line
saying so. A library without a record (built by an earlier version) is loaded in a child process
first, and recorded when that works.

The handler names its model by a key, a hash of the model's MJB bytes (:func:`model_key`), rather
than by its address: the compiled training step is then the same program in every process, and
JAX's persistent compilation cache serves it to the next run with the same model and shapes.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

TARGET = "wfjax_mj_advance"
SOURCE = Path(__file__).with_name("mj_ffi.cc")


def _cache_dir() -> Path:
    """``$WFJAX_CACHE``, else ``$XDG_CACHE_HOME/wfjax`` (``~/.cache/wfjax``)."""
    if os.environ.get("WFJAX_CACHE"):
        return Path(os.environ["WFJAX_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "wfjax"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _record(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _loads_in_child(path: Path) -> str | None:
    """None if ``path`` loads (``dlopen``) and exports the handler in a fresh process, else why not."""
    code = f"import ctypes; lib = ctypes.CDLL({str(path)!r}); lib.WfjaxMjAdvance; lib.WfjaxMjRegister"
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError) as e:
        return f"cannot start a child process to load it: {e}"
    if p.returncode == 0:
        return None
    if p.returncode < 0:
        return f"loading it killed a child process ({signal_name(-p.returncode)})"
    return (p.stderr.strip().splitlines() or ["it does not load"])[-1]


def signal_name(n: int) -> str:
    import signal

    try:
        return signal.Signals(n).name
    except ValueError:
        return f"signal {n}"


def check_cached(path: Path) -> str | None:
    """None if the cached library ``path`` is sound (its SHA-256 is the recorded one; without a
    record: it loads in a child process, which then records it), else what is wrong with it."""
    try:
        want = _record(path).read_text().split()[0] if _record(path).exists() else None
        have = _digest(path)
    except (OSError, IndexError) as e:
        return f"cannot read it: {e.strerror or e}"
    if want is not None:
        return None if want == have else "its content is not the one built (SHA-256 differs)"
    why = _loads_in_child(path)
    if why is None:
        _write_record(path, have)
    return why


def _write_record(path: Path, digest: str) -> None:
    tmp = _record(path).with_name(_record(path).name + f".{os.getpid()}.tmp")
    tmp.write_text(f"{digest}  {path.name}\n")
    os.replace(tmp, _record(path))


def _libmujoco() -> Path:
    import mujoco

    libs = sorted(glob.glob(str(Path(mujoco.__file__).parent / "libmujoco.so*")))
    if not libs:
        raise RuntimeError("libmujoco.so not found next to the mujoco package")
    return Path(libs[-1])


def _build(out: Path) -> None:
    """Compile mj_ffi.cc into ``out`` (atomically)."""
    import jax
    import mujoco

    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        raise RuntimeError("no C++ compiler (c++ / g++) on PATH")
    lib = _libmujoco()
    inc = Path(mujoco.__file__).parent / "include"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        so = Path(tmp) / out.name
        cmd = [cxx, "-O2", "-std=c++17", "-shared", "-fPIC", f"-I{jax.ffi.include_dir()}", f"-I{inc}", str(SOURCE),
               "-o", str(so), f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}"]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"compiling {SOURCE.name} failed: {p.stderr.strip().splitlines()[-1:]}")
        why = _loads_in_child(so)
        if why is not None:
            raise RuntimeError(f"the freshly built {SOURCE.name} does not load: {why}")
        digest = _digest(so)
        os.replace(so, out)
        _write_record(out, digest)


_LOADING = threading.Lock()  # the first use may come from several tracing threads at once


def _library() -> ctypes.CDLL | None:
    """The handler's library, built if needed and registered with XLA once per process (None: use
    the callback)."""
    with _LOADING:
        return _load_library()


@functools.cache
def _load_library() -> ctypes.CDLL | None:
    if os.environ.get("WFJAX_MJ_FFI", "1") == "0":
        return None
    try:
        import jax
        import mujoco

        key = hashlib.sha256(SOURCE.read_bytes() + f"{jax.__version__}|{mujoco.__version__}|{sys.version}".encode())
        path = _cache_dir() / f"mj_ffi-{key.hexdigest()[:16]}.so"
        damaged = check_cached(path) if path.exists() else None
        if damaged is not None:
            print(f"wfjax: the cached C MuJoCo FFI handler {path} is damaged ({damaged}); rebuilding it",
                  file=sys.stderr)
            path.unlink(missing_ok=True)
        if not path.exists():
            if damaged is None:
                print(f"wfjax: building the C MuJoCo FFI handler into {path} (once per source, JAX and MuJoCo "
                      "version)", file=sys.stderr)
            _build(path)
        lib = ctypes.CDLL(str(path))
        lib.WfjaxMjRegister.argtypes = [ctypes.c_int64, ctypes.c_void_p]
        lib.WfjaxMjRegister.restype = ctypes.c_int
        jax.ffi.register_ffi_target(TARGET, jax.ffi.pycapsule(lib.WfjaxMjAdvance), platform="cpu")
        return lib
    except Exception as e:  # noqa: BLE001 — any failure means: use the callback
        print(f"wfjax: C MuJoCo FFI handler unavailable ({e}); using jax.pure_callback", file=sys.stderr)
        return None


def available() -> bool:
    """Whether the handler is built and registered with XLA (False: use the callback)."""
    return _library() is not None


# key -> the model registered under it; kept alive here because the handler holds its address
_REGISTERED: dict[int, object] = {}
_REGISTERING = threading.Lock()  # traces run in more than one thread (the map roll-out compiles in the background)


def model_key(model) -> int:
    """The handler's ``model`` attribute for ``model``: 63 bits of the SHA-256 of its MJB bytes, the
    same in every process for the same model. Registers the model on first use; an equal model
    (same bytes) loaded later shares the first one's registration."""
    import mujoco

    lib = _library()
    if lib is None:
        raise RuntimeError("the C MuJoCo FFI handler is not available")
    mjb = np.empty(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, mjb)
    key = int.from_bytes(hashlib.sha256(mjb.tobytes()).digest()[:8], "little") >> 1
    with _REGISTERING:
        if key not in _REGISTERED:
            if lib.WfjaxMjRegister(key, model._address) != 0:
                raise RuntimeError(f"model key {key} is registered for another model")
            _REGISTERED[key] = model
    return key
