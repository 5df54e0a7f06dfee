"""Micro-batching (wfjax.core.batching): chunked evaluation equals the plain vmapped one."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wfjax.core.batching import chunk_size, microbatched


@given(batch=st.integers(1, 200), cap=st.integers(0, 64))
def test_chunk_size_is_the_largest_divisor_within_the_cap(batch, cap):
    m = chunk_size(batch, cap)
    if cap <= 0 or batch <= cap:
        assert m == batch
    else:
        assert batch % m == 0 and 1 <= m <= cap
        assert all(batch % d for d in range(m + 1, cap + 1))


def f(tree, y):
    """A per-row function with a pytree input, a scalar and a vector output and a zero-size leaf."""
    a, b = tree["a"], tree["b"]
    return {"s": jnp.sum(a * y) + b, "v": jnp.cumsum(a) * b, "empty": tree["e"] * 2.0}


@pytest.mark.parametrize("batch,cap", [(12, 4), (12, 5), (7, 3), (6, 6), (6, 0), (6, 100)])
def test_microbatched_equals_vmap(batch, cap):
    rng = np.random.default_rng(batch + cap)
    tree = {"a": jnp.asarray(rng.normal(size=(batch, 5)), jnp.float32),
            "b": jnp.asarray(rng.normal(size=batch), jnp.float32), "e": jnp.zeros((batch, 0), jnp.float32)}
    y = jnp.asarray(rng.normal(size=(batch, 5)), jnp.float32)
    ref = jax.vmap(f)(tree, y)
    out = jax.jit(microbatched(jax.vmap(f), cap))(tree, y)
    for k in ref:
        assert out[k].shape == ref[k].shape
        np.testing.assert_allclose(np.asarray(out[k]), np.asarray(ref[k]), rtol=1e-6, atol=1e-6)
