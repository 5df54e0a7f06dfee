"""Build and register the XLA FFI handler of the C MuJoCo engine (``mj_ffi.cc``).

The handler runs a control step of the whole batch inside XLA's CPU runtime, without Python, where
the ``pure_callback`` path adds its callback machinery to every control step
(``benchmarks/ffi_vs_callback.py``; results are bit-identical between the two, tested). It is compiled once
per source / JAX / MuJoCo version with the system's C++ compiler against the XLA FFI headers that
jaxlib ships (``jax.ffi.include_dir()``) and the ``libmujoco`` of the installed wheel, into
``$WFJAX_CACHE`` (default ``~/.cache/wfjax``); the build takes about 10 s. Without a compiler the
engine falls back to the callback (one warning line). ``WFJAX_MJ_FFI=0`` forces the callback.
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
from pathlib import Path

TARGET = "wfjax_mj_advance"
SOURCE = Path(__file__).with_name("mj_ffi.cc")


def _cache_dir() -> Path:
    return Path(os.environ.get("WFJAX_CACHE") or Path.home() / ".cache" / "wfjax")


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
        os.replace(so, out)


@functools.cache
def available() -> bool:
    """Whether the handler is built and registered with XLA (False: use the callback)."""
    if os.environ.get("WFJAX_MJ_FFI", "1") == "0":
        return False
    try:
        import jax
        import mujoco

        key = hashlib.sha256(SOURCE.read_bytes() + f"{jax.__version__}|{mujoco.__version__}|{sys.version}".encode())
        path = _cache_dir() / f"mj_ffi-{key.hexdigest()[:16]}.so"
        if not path.exists():
            _build(path)
        lib = ctypes.CDLL(str(path))
        jax.ffi.register_ffi_target(TARGET, jax.ffi.pycapsule(lib.WfjaxMjAdvance), platform="cpu")
        return True
    except Exception as e:  # noqa: BLE001 — any failure means: use the callback
        print(f"wfjax: C MuJoCo FFI handler unavailable ({e}); using jax.pure_callback", file=sys.stderr)
        return False
