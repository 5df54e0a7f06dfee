"""The learner axis over devices and hosts (``jax.sharding``): a 1-D ``Mesh`` named "learners" and
a ``NamedSharding`` that splits the leading (learner) axis of every carry leaf.

Multi-host: call :func:`initialize_distributed` (``jax.distributed.initialize``) first in every
process; the mesh then spans all hosts' devices and host reads go through ``process_allgather``.
"""

from __future__ import annotations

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


def per_shard(fn, mesh: Mesh):
    """``fn`` applied independently to every device's block of learners (``jax.shard_map``):
    learners never interact, so the loop needs no collective (a batch-level ``any`` stays local)."""
    p = PartitionSpec("learners")
    return jax.shard_map(fn, mesh=mesh, in_specs=(p,), out_specs=p, check_vma=False)


def to_host(x) -> np.ndarray:
    """A (possibly sharded, possibly multi-host) array as one numpy array on every host."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)


def initialize_distributed(**kwargs) -> None:
    """Multi-host start-up; must run before any other JAX call (see README, "Several hosts")."""
    jax.distributed.initialize(**kwargs)
