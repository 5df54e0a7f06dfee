"""The C MuJoCo physics backend inside the trainer (issue 12): determinism over thread counts, a
bit-identical resume with the C state in the checkpoint, the config checks, and the sweep path."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from wfjax.core import basis, ngnet
from wfjax.io import checkpoint as ck
from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from wfjax.cli.train import compose, train_main
from wfjax.cli.config import ConfigError, build
from wfjax.cli.run import Run

TABLES = ("returns.csv", "lengths.csv", "outcomes.csv")


@pytest.fixture(scope="module")
def bf(tmp_path_factory):
    path = tmp_path_factory.mktemp("bf") / "bf6.dat"
    ngnet.save_dat(basis.space_filling(6, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=3), path)
    return path


def _args(bf, tmp, name, *extra):
    return ["task=jump", "method=wfdcob", "seeds=3", "episodes=6", "chunk=60", f"bf={bf}", "task.env.max_time=0.3",
            "physics=mujoco", f"out={tmp}", f"name={name}", "progress=false", *extra]


@pytest.mark.slow
def test_returns_do_not_depend_on_the_thread_count(tmp_path, bf):
    tables = {}
    for threads in (1, 2):
        run = Run(compose(_args(bf, tmp_path, f"t{threads}", f"physics_threads={threads}",
                                "checkpoint.enabled=false")), tmp_path / f"t{threads}")
        run.train(progress=False)
        tables[threads] = [(tmp_path / f"t{threads}" / t).read_text() for t in TABLES]
        assert run.resolved["physics"] == "mujoco" and run.resolved["physics_threads"] == threads
    assert tables[1] == tables[2]
    assert len(tables[1][0].splitlines()) == 7  # header + 6 episodes


@pytest.mark.slow
def test_resume_with_the_c_state_is_bit_identical(tmp_path, bf):
    ckpt = {"every_episodes": 2, "every_chunks": 0, "keep": 5, "min_interval_s": 0}
    a = Run(compose(_args(bf, tmp_path, "a")), tmp_path / "a")
    a.train(progress=False, checkpoint=ckpt)
    b = Run(compose(_args(bf, tmp_path, "b")), tmp_path / "b")

    def hook(carry, chunks):
        if chunks == 3:
            raise KeyboardInterrupt

    with pytest.raises(ck.TrainingInterrupted):
        b.train(progress=False, checkpoint=ckpt, on_chunk=hook)
    carry, _, _ = Run.from_dir(tmp_path / "b").restore()
    words = carry[0].env.phys.words
    assert words.dtype == np.uint32 and words.shape[0] == 3  # the float64 C rows are in the checkpoint
    assert train_main([f"resume={tmp_path / 'b'}", "progress=false"]) == 0
    for t in TABLES:
        assert (tmp_path / "a" / t).read_text() == (tmp_path / "b" / t).read_text(), t
    ca, _, _ = Run.from_dir(tmp_path / "a").restore()
    cb, _, _ = Run.from_dir(tmp_path / "b").restore()
    for x, y in zip(jax.tree.leaves(ca), jax.tree.leaves(cb)):
        assert np.array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("override,words", [("physics=ode", "physics must be one of auto, mujoco, mjx"),
                                            ("physics_threads=0", "physics_threads must be >= 1"),
                                            ("physics_threads=two", "physics_threads must be an integer")])
def test_bad_physics_values_are_one_line_errors(override, words):
    with pytest.raises(ConfigError, match=words) as info:
        build(compose(["task=jump", override]))
    assert "\n" not in str(info.value)


def test_physics_auto_is_c_mujoco_on_the_cpu():
    c = build(compose(["task=crawl", "seeds=1"]))
    env = c.env
    assert env.physics == "mujoco" and c.resolved["physics"] == "mujoco" and env.cpu_microbatch == 0


def test_a_batch_gets_at_most_one_thread_per_simulation():
    """The threads fitted to the run's mesh (share_cores) bound each Batch, which never runs more
    threads than it has simulations (a 1-learner block steps on one); an explicit count is kept."""
    from wfjax.envs import usable_cores
    from wfjax.envs.humanoid_model import PhysicsConfig
    from wfjax.envs.humanoid_physics import make_physics

    eng = make_physics("mujoco", PhysicsConfig(), 0)
    eng.share_cores(1)
    assert eng.threads == usable_cores()
    eng.share_cores(10 * usable_cores())
    assert eng.threads == 1
    eng.threads = 3  # as fitted on a 3-core machine
    assert [eng._batch(n)[0].nthread for n in (1, 2, 5)] == [1, 2, 3]
    fixed = make_physics("mujoco", PhysicsConfig(), 2)
    fixed.share_cores(64)
    assert fixed.threads == 2


@pytest.mark.slow
def test_sweep_with_the_c_backend(tmp_path, bf):
    """A 2-setting sweep x 2 seeds as one batch: one callback steps all four learners."""
    run = Run(compose(_args(bf, tmp_path, "s", "seeds=2", "sweep.tau0=[0.1,5.0]", "checkpoint.enabled=false")),
              tmp_path / "s")
    summary = run.train(progress=False)
    assert summary["learners"] == 4 and (tmp_path / "s" / "sweep.json").is_file()


SHARDED = """
import sys
from pathlib import Path
import jax
import numpy as np
from wfjax.cli.train import compose
from wfjax.cli.run import Run
from wfjax.envs import usable_cores
from wfjax.envs.humanoid_physics import default_threads

out, bf = Path(sys.argv[1]), sys.argv[2]
assert len(jax.devices()) == 2
for name, extra in (("sharded", []), ("single", ["devices=1"])):
    args = ["task=jump", "method=dcob", "seeds=3", "episodes=5", "chunk=60", f"bf={bf}", "task.env.max_time=0.3",
            "physics=mujoco", "progress=false", "checkpoint.enabled=false", f"out={out}", f"name={name}"]
    run = Run(compose(args + extra), out / name)
    run.train(progress=False)
    assert (run.mesh.devices.size, run.n_padded) == ((2, 4) if name == "sharded" else (1, 3))
    # the Batches of the mesh's devices share the cores; one device (devices=1) gets all of them
    assert run.env.engine.threads == max(1, usable_cores() // run.mesh.devices.size), name
    np.save(out / f"{name}.npy", np.asarray(run.carry[1].returns)[:3])
run = Run(compose(args[:-1] + ["name=explicit", "physics_threads=5", "devices=1"]), out / "explicit")
assert run.env.engine.threads == 5  # an explicit count is kept
assert default_threads() == max(1, usable_cores() // 2) and default_threads(1) == usable_cores()
jax.default_backend = lambda: "gpu"  # physics on the host of another backend: the CPU devices run nothing
assert default_threads() == usable_cores()
"""


@pytest.mark.slow
def test_each_cpu_device_steps_its_own_block(tmp_path, bf):
    """Two CPU devices: each device's callback steps its block of learners in its own Batch, on half
    the cores by default (all of them when another backend trains); the per-learner returns equal the
    one-device run's."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    p = subprocess.run([sys.executable, "-c", SHARDED, str(tmp_path), str(bf)], capture_output=True, text=True,
                       env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    np.testing.assert_array_equal(np.load(tmp_path / "sharded.npy"), np.load(tmp_path / "single.npy"))


def test_null_env_option_means_the_mjcf_value_not_the_task_default():
    """task.env.friction=null restores the MJCF's friction (the round-1 defaults), it is not dropped."""
    env = build(compose(["task=crawl", "method=dcob", "task.env.friction=null", "task.env.cone=pyramidal"])).env
    assert env.config.friction is None and env.config.cone == "pyramidal"
    assert float(env.mj_model.geom_friction[1, 0]) == 2.0
    env = build(compose(["task=crawl", "method=dcob"])).env
    assert env.config.friction == 100.0 and float(env.mj_model.geom_friction[1, 0]) == 100.0
