"""The learner axis over devices and hosts (``jax.sharding``): a 1-D ``Mesh`` named "learners" and
a ``NamedSharding`` that splits the leading (learner) axis of every carry leaf.

Several processes (``distributed.*`` on the command line, joined by :func:`wfjax.train.devices.join_processes`):
the mesh spans every process's devices, host reads go through ``process_allgather``
(:func:`to_host`), host-side decisions are process 0's (a Ctrl-C: any process's; :func:`agree`), only
process 0 writes the run folder (:func:`is_primary`) and prints the info lines (:func:`note`); the
checkpoints are written by all of them (orbax).
"""

from __future__ import annotations

import sys

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


class ShardingError(ValueError):
    """The learner batch does not fit the devices (one-line message)."""


def learner_mesh(n_learners: int, devices: int | None = None, pad: bool = True) -> tuple[Mesh, int]:
    """A mesh over ``devices`` devices (default: all, at most one per learner) and the padded batch
    size (a multiple of the device count)."""
    avail = jax.devices()
    d = min(len(avail), n_learners) if devices is None else int(devices)
    if d > len(avail):
        raise ShardingError(f"devices={d} but only {len(avail)} {avail[0].platform} devices are visible "
                            f"(on the CPU, set XLA_FLAGS=--xla_force_host_platform_device_count={d})")
    padded = -(-n_learners // d) * d
    if padded != n_learners and not pad:
        raise ShardingError(f"{n_learners} learners do not divide evenly over {d} devices; "
                            f"use a multiple of {d} or pad=true")
    return Mesh(np.asarray(avail[:d]), ("learners",), axis_types=(jax.sharding.AxisType.Auto,)), padded


def cpu_devices_of(mesh: Mesh) -> int | None:
    """The CPU devices ``mesh`` trains on (None when it is on another platform, whose runs leave
    the CPU device count alone on resume and evaluation)."""
    return int(mesh.devices.size) if mesh.devices.flat[0].platform == "cpu" else None


def spec(mesh: Mesh) -> NamedSharding:
    """Sharding of the leading (learner) axis; used as a pytree prefix for the whole carry."""
    return NamedSharding(mesh, PartitionSpec("learners"))


def whole(mesh: Mesh):
    """Where a batch that does not fit ``mesh``'s sharding goes (a checkpoint of another device
    count, before it is re-padded): the first device, or with several processes a copy on every
    device (each process can read it)."""
    if jax.process_count() > 1:
        return NamedSharding(mesh, PartitionSpec())
    return jax.sharding.SingleDeviceSharding(mesh.devices.flat[0])


def per_shard(fn, mesh: Mesh):
    """``fn`` applied independently to every device's block of learners (``jax.shard_map``):
    learners never interact, so the loop needs no collective (a batch-level ``any`` stays local)."""
    p = PartitionSpec("learners")
    return jax.shard_map(fn, mesh=mesh, in_specs=(p,), out_specs=p, check_vma=False)


def to_host(x):
    """A (possibly sharded, possibly multi-host) array, or a pytree of them, as numpy arrays on every
    host (with several processes one collective: every process calls it at the same point)."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return jax.tree.map(np.asarray, multihost_utils.process_allgather(x, tiled=True))
    return jax.tree.map(np.asarray, x)


def local_devices(mesh: Mesh) -> int:
    """The devices of ``mesh`` that belong to this process."""
    return sum(d.process_index == jax.process_index() for d in mesh.devices.flat)


def is_primary() -> bool:
    """This process writes the run folder: process 0 of a multi-process run, or the only process."""
    return jax.process_index() == 0


def note(message: str) -> None:
    """``message`` on stderr from process 0 only: a line that every process would print alike
    (resuming, extending, a learner dropped, an interrupted run's checkpoints)."""
    if is_primary():
        print(message, file=sys.stderr)


def agree(flag: bool, any_process: bool = False) -> bool:
    """Process 0's ``flag`` on every process (``any_process``: whether any process's flag is set): a
    host-side decision (the wall clock, Ctrl-C) that all processes must take at the same chunk
    boundary. A collective with several processes."""
    if jax.process_count() == 1:
        return bool(flag)
    from jax.experimental import multihost_utils

    if any_process:
        return bool(np.asarray(multihost_utils.process_allgather(np.asarray([bool(flag)]))).any())
    return bool(multihost_utils.broadcast_one_to_all(np.asarray(bool(flag))))


def agree_text(text: str, size: int = 4096) -> str:
    """Process 0's ``text`` (at most ``size`` UTF-8 bytes) on every process, e.g. a run folder named
    after the time it started."""
    if jax.process_count() == 1:
        return text
    from jax.experimental import multihost_utils

    raw = np.zeros(size, np.uint8)
    data = text.encode()[:size]
    raw[: len(data)] = np.frombuffer(data, np.uint8)
    out = np.asarray(multihost_utils.broadcast_one_to_all(raw))
    return bytes(out[out != 0]).decode()
