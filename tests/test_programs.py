"""Exported programs reused across processes (wfjax/train/programs.py): a second compile of the same
function, description and arguments loads the program instead of tracing it, and computes bitwise
what a plain jit computes; anything in the key that changes, or an unreadable file, traces again;
the training command's default run gives the same logs with the cache as without it."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wfjax.cli.train import train_main
from wfjax.train import programs
from wfjax.train.programs import ProgramCache, program_key


class Traced:
    """A function of a pytree onto itself that counts how often JAX traces it."""

    def __init__(self):
        self.traces = 0

    def __call__(self, tree):
        self.traces += 1
        a, b = tree["a"], tree["b"]
        return {"a": jnp.sin(a) * b[0] + jnp.cumsum(a) / 3.0, "b": b * jnp.float32(1.0001) - jnp.sum(a)}


def args(n: int = 5, seed: int = 0):
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    return {"a": jax.random.normal(k1, (n,)), "b": jax.random.uniform(k2, (3,))}


def files(root: Path) -> list[Path]:
    return sorted(root.glob(f"*{programs.SUFFIX}"))


def test_second_compile_loads_the_program_and_matches_jit(tmp_path):
    fn, x = Traced(), args()
    want = jax.tree.map(np.asarray, jax.jit(Traced())(x))
    first = ProgramCache(tmp_path).compile("f", fn, x, {"run": 1})
    assert fn.traces == 1 and len(files(tmp_path)) == 1
    second = ProgramCache(tmp_path).compile("f", fn, x, {"run": 1})  # a new cache object: as a new process
    assert fn.traces == 1, "traced again instead of loading the exported program"
    for got in (first(x), second(x)):
        for k in want:
            np.testing.assert_array_equal(np.asarray(got[k]), want[k])


@pytest.mark.parametrize("change", ["description", "name", "shape", "dtype"])
def test_anything_in_the_key_traces_again(tmp_path, change):
    fn, x = Traced(), args()
    ProgramCache(tmp_path).compile("f", fn, x, {"run": 1})
    name, desc, y = "f", {"run": 1}, x
    if change == "description":
        desc = {"run": 2}
    elif change == "name":
        name = "g"
    elif change == "shape":
        y = args(6)
    else:
        y = {"a": x["a"].astype(jnp.float16), "b": x["b"]}
    got = ProgramCache(tmp_path).compile(name, fn, y, desc)(y)
    assert fn.traces == 2 and len(files(tmp_path)) == 2
    want = jax.jit(Traced())(y)
    for k in want:
        np.testing.assert_array_equal(np.asarray(got[k]), np.asarray(want[k]))


def test_key_covers_the_code(monkeypatch):
    x = args()
    leaves, treedef = jax.tree.flatten(x)
    before = program_key("f", {"run": 1}, leaves, treedef)
    assert program_key("f", {"run": 1}, leaves, treedef) == before
    monkeypatch.setattr(programs, "code_fingerprint", lambda: "another version of wfjax")
    assert program_key("f", {"run": 1}, leaves, treedef) != before


def test_unreadable_file_is_a_miss_and_is_rewritten(tmp_path):
    fn, x = Traced(), args()
    ProgramCache(tmp_path).compile("f", fn, x, {"run": 1})
    (path,) = files(tmp_path)
    path.write_bytes(path.read_bytes()[:100])  # truncated (a crash mid-write cannot leave this: writes are atomic)
    got = ProgramCache(tmp_path).compile("f", fn, x, {"run": 1})(x)
    assert fn.traces == 2 and files(tmp_path) == [path] and path.stat().st_size > 100
    np.testing.assert_array_equal(np.asarray(got["a"]), np.asarray(jax.jit(Traced())(x)["a"]))
    assert not list(tmp_path.glob("*.tmp"))


def test_only_the_newest_programs_are_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(programs, "KEEP", 2)
    fn, x = Traced(), args()
    for run in range(4):
        ProgramCache(tmp_path).compile("f", fn, x, {"run": run})
    kept = files(tmp_path)
    leaves, treedef = jax.tree.flatten(x)
    assert kept == sorted(ProgramCache(tmp_path).path("f", program_key("f", {"run": r}, leaves, treedef))
                          for r in (2, 3))


TINY = ["seeds=3", "episodes=6", "chunk=40", "progress=false"]


@pytest.mark.slow
def test_training_with_the_cache_logs_what_training_without_it_logs(tmp_path, monkeypatch):
    """The default navigation method through train_main: without the cache, filling it, and from it
    (the chunk loaded, not traced) -- the same returns, lengths and outcomes, byte for byte."""
    cache = tmp_path / "programs"
    assert train_main(TINY + [f"out={tmp_path}", "name=plain"]) == 0
    assert train_main(TINY + [f"out={tmp_path}", "name=fill"], programs=str(cache)) == 0
    (path,) = files(cache)

    def no_export(*a, **k):
        raise AssertionError("the chunk was traced and exported again")

    monkeypatch.setattr(jax.export, "export", no_export)
    assert train_main(TINY + [f"out={tmp_path}", "name=reuse"], programs=str(cache)) == 0
    assert files(cache) == [path]
    for table in ("returns.csv", "lengths.csv", "outcomes.csv"):
        plain = (tmp_path / "plain" / table).read_bytes()
        assert (tmp_path / "fill" / table).read_bytes() == plain, table
        assert (tmp_path / "reuse" / table).read_bytes() == plain, table


def test_a_function_that_cannot_be_exported_is_left_to_the_caller(tmp_path):
    def host_call(tree):  # a Python callback: no exported program can hold it
        return {"a": jax.pure_callback(lambda v: np.asarray(v) * 2, jax.ShapeDtypeStruct((5,), jnp.float32), tree["a"]),
                "b": tree["b"]}

    with pytest.warns(UserWarning, match="not exported"):
        assert ProgramCache(tmp_path).compile("f", host_call, args(), {"run": 1}) is None
    assert not files(tmp_path)


class Box:
    """A pytree node whose static data is an object printed with its address."""

    def __init__(self, x, meta):
        self.x, self.meta = x, meta


jax.tree_util.register_pytree_node(Box, lambda b: ((b.x,), b.meta), lambda meta, xs: Box(xs[0], meta))


def test_key_ignores_object_addresses_in_static_tree_data():
    """Static node data that prints its address (MJX's contact arrays do) gives one key for the same
    content, not one per process."""
    trees = [Box(jnp.zeros(3), object()) for _ in range(3)]
    assert len({str(jax.tree.structure(t)) for t in trees}) == 3  # the addresses differ
    keys = {program_key("f", {"run": 1}, *jax.tree.flatten(t)) for t in trees}
    assert len(keys) == 1


def test_key_is_the_same_in_every_process():
    """The key of arrays sharded over two CPU devices, computed in fresh processes: a set of devices
    iterates in an order that can differ between processes, the mesh's order does not."""
    import os
    import subprocess
    import sys

    code = ("import jax, jax.numpy as jnp; from jax.sharding import Mesh, NamedSharding, PartitionSpec as P; "
            "from wfjax.train.programs import program_key; "
            "mesh = Mesh(jax.devices(), ('learners',)); "
            "x = jax.device_put(jnp.zeros((4, 3)), NamedSharding(mesh, P('learners'))); "
            "print(program_key('f', {'run': 1}, *jax.tree.flatten({'x': x, 'y': x[:, 0]})))")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    keys = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                           check=True).stdout.strip() for _ in range(4)}
    assert len(keys) == 1 and len(next(iter(keys))) == 32, keys
