"""Consecutive micro-batches of a vmapped computation.

XLA's CPU runtime (jaxlib 0.10.2) can deadlock on the vmapped MJX humanoid step once the batch
passes about 48 learners: the compiled step starts, every worker thread parks and the computation
never completes (seen at 64, 128 and 256 learners; `results/humanoid_env.md`).
Splitting the learner axis into chunks of at most 32 that run one after another (``jax.lax.map``
over chunks, each chunk vmapped) avoids it. Every learner's computation is unchanged, so results do
not depend on the chunk size.
"""

from __future__ import annotations

import jax


def auto_cap(env) -> int:
    """The micro-batch size ``loop.microbatch=auto`` picks: the env's ``cpu_microbatch`` on the CPU
    backend (the MJX humanoid: 32; 0 for the maze), 0 (off) elsewhere."""
    return int(env.cpu_microbatch) if jax.default_backend() == "cpu" else 0


def chunk_size(batch: int, cap: int) -> int:
    """The largest divisor of ``batch`` that is at most ``cap`` (``batch`` itself when cap <= 0)."""
    if cap <= 0 or batch <= cap:
        return batch
    return max(d for d in range(1, cap + 1) if batch % d == 0)


def microbatched(fn, cap: int):
    """``fn`` (batched along axis 0 of every argument leaf and output leaf) run on consecutive
    chunks of ``chunk_size(B, cap)`` learners; identical to ``fn`` where one chunk covers B."""

    def run(*args):
        B = jax.tree.leaves(args)[0].shape[0]
        m = chunk_size(B, cap)
        if m == B:
            return fn(*args)
        n = B // m
        chunks = jax.tree.map(lambda x: x.reshape((n, m) + x.shape[1:]), args)
        out = jax.lax.map(lambda a: fn(*a), chunks)
        return jax.tree.map(lambda x: x.reshape((B,) + x.shape[2:]), out)

    return run
