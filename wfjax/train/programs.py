"""Traced programs kept across processes: the training chunk, traced and lowered once, exported
(``jax.export``) into a file named by a key of everything its program is traced from, so that a
later run of the same configuration on the same machine skips tracing and lowering (XLA compilation
of the program then comes from JAX's persistent compilation cache; the start-up it saves is measured
in results/engineering.md).

The key covers the bytes of every file of the ``wfjax`` package, the versions of Python, jax,
jaxlib, numpy, mujoco and mujoco-mjx, JAX's configuration values, the caller's description of the
run (the resolved configuration, including the contents of a basis-function file it names), and
the arguments' tree, shapes, dtypes, shardings and devices. A run that misses traces as usual and
writes the file (atomically; the :data:`KEEP` most recently used files are kept); both paths compile the same
exported program, so their results are identical. An unreadable file counts as a miss.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import json
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Callable

import jax

KEEP = 16  # exported programs kept in a cache folder (the least recently used go first)
SUFFIX = ".jexp"


@functools.cache
def code_fingerprint() -> str:
    """sha256 of every file of the wfjax package (bytecode caches excluded) and of the versions of
    the interpreter and of the libraries whose code the traced programs contain."""
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parents[1]
    for p in sorted(pkg.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc":
            h.update(str(p.relative_to(pkg)).encode() + b"\0" + p.read_bytes() + b"\0")
    for dist in ("jax", "jaxlib", "numpy", "mujoco", "mujoco-mjx"):
        try:
            version = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            version = None
        h.update(f"{dist}={version}\0".encode())
    h.update(sys.version.encode())
    return h.hexdigest()


def _jax_config() -> dict:
    return {k: v for k, v in sorted(jax.config.values.items()) if isinstance(v, (str, int, float, bool, type(None)))}


def _signature(leaves, treedef) -> list:
    """The arguments' tree (without the object addresses that static node data such as MJX's
    contact arrays print: those come from the model, which the code and configuration determine),
    shapes, dtypes, shardings and devices."""
    return [re.sub(r" at 0x[0-9a-fA-F]+", "", str(treedef))] + [
        (x.shape, str(x.dtype), repr(x.sharding), [(d.id, d.platform, d.device_kind, d.process_index)
                                                  for d in _devices_in_order(x.sharding)]) for x in leaves]


def _devices_in_order(s) -> list:
    """A sharding's devices in its mesh's order (a set's order varies between processes)."""
    mesh = getattr(s, "mesh", None)
    return list(mesh.devices.flat) if mesh is not None else sorted(s.device_set, key=lambda d: d.id)


def program_key(name: str, description: dict, leaves, treedef) -> str:
    """The cache key of program ``name`` of a run described by ``description`` (JSON-able) on the
    arguments ``leaves`` (flattened with ``treedef``)."""
    material = {"name": name, "code": code_fingerprint(), "jax_config": _jax_config(), "run": description,
                "args": _signature(leaves, treedef)}
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=repr).encode()).hexdigest()[:32]


class ProgramCache:
    """Exported programs in the folder ``root`` (see the module docstring)."""

    def __init__(self, root: Path | str):
        self.root = Path(root)

    def path(self, name: str, key: str) -> Path:
        return self.root / f"{name}-{key}{SUFFIX}"

    def _load(self, path: Path):
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # noqa: BLE001 - missing, truncated or from another format version: a miss
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # the most recently used
        return exported

    def _store(self, path: Path, blob: bytes) -> None:
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            tmp.write_bytes(blob)
            os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
            for old in sorted(self.root.glob(f"*{SUFFIX}"), key=lambda p: p.stat().st_mtime)[:-KEEP]:
                old.unlink(missing_ok=True)
        except OSError:  # a read-only or full cache folder: the run goes on without it
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)

    def compile(self, name: str, fn: Callable, args, description: dict, donate: bool = False):
        """``fn(args)`` (args a pytree of arrays, every output leaf sharded like the input leaf of the same
        position: ``fn`` maps the tree onto itself) compiled from the exported program: loaded
        from the cache, or traced, exported and stored. Returns a function of ``args``'s tree, or
        None (with a warning) where ``fn`` cannot be exported; ``donate``: its argument's buffers
        are donated."""
        leaves, treedef = jax.tree.flatten(args)
        shardings = [x.sharding for x in leaves]
        path = self.path(name, program_key(name, description, leaves, treedef))
        exported = self._load(path)
        if exported is None:
            def flat(*xs):
                return jax.tree.leaves(fn(jax.tree.unflatten(treedef, xs)))

            specs = [jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding) for x in leaves]
            try:
                blob = jax.export.export(jax.jit(flat, in_shardings=shardings, out_shardings=shardings))(*specs).serialize()
            except Exception as e:  # noqa: BLE001 - e.g. a custom call jax.export does not allow
                warnings.warn(f"{name}: not exported ({type(e).__name__}: {str(e).splitlines()[0][:200]}); "
                              "compiled without the program cache", stacklevel=2)
                return None
            self._store(path, blob)
            exported = jax.export.deserialize(bytearray(blob))  # the program a later run loads
        call = jax.jit(exported.call, in_shardings=shardings, out_shardings=shardings,
                       donate_argnums=tuple(range(len(leaves))) if donate else ())
        compiled = call.lower(*leaves).compile()
        return lambda tree: jax.tree.unflatten(treedef, compiled(*treedef.flatten_up_to(tree)))
