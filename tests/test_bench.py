"""The benchmark's physics-only baseline: replaying a recorded trainer window on the bare env must
reproduce the trainer's own physical trajectory (otherwise ``overhead_vs_replay`` would compare
different solver work)."""

import sys
import types

import jax
import numpy as np
import pytest

from benchmarks.bench import command_line, record_window, replay
from wfjax.core import basis, ngnet
from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from wfjax.cli.train import compose
from wfjax.cli.config import build
from wfjax.train.batch import Batch


@pytest.mark.slow
def test_replayed_window_reproduces_the_trainers_physics(tmp_path):
    bf = tmp_path / "bf4.dat"
    ngnet.save_dat(basis.space_filling(4, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=3), bf)
    cfg = compose(["task=crawl", "method=wfdcob", "seeds=3", "episodes=50", f"bf={bf}", "task.env.max_time=0.1",
                   "loop.decide_fraction=0.34", "loop.decide_passes=1", f"out={tmp_path}", "name=r",
                   "progress=false"])
    run = Batch(build(cfg))  # the learners alone: no run folder
    carry = run.init()
    T = 70  # 0.1 s episodes = 20 control steps: several resets per learner
    q, moved, reset = window = record_window(run.trainer, carry, T)
    trained = jax.jit(lambda c: jax.lax.scan(lambda c, _: (run.trainer.iteration(c), None), c, None, length=T)[0])(carry)
    replayed = jax.jit(jax.vmap(lambda s, w: replay(run.env, s, w)))(carry[0].env, window)

    assert q.shape == (3, T, 5) and moved.shape == reset.shape == (3, T)
    assert np.asarray(reset).sum(1).min() >= 2  # the window crosses episode ends
    assert not np.asarray(moved).all()  # and learners stood still while waiting for a slot
    steps = np.asarray(trained[0].env_steps - carry[0].env_steps)
    np.testing.assert_array_equal(np.asarray(moved).sum(1), steps)
    np.testing.assert_array_equal(np.asarray(reset).sum(1), np.asarray(trained[0].episode - carry[0].episode))
    env = run.env
    for a, b in [(env.qpos(replayed), env.qpos(trained[0].env)), (env.qvel(replayed), env.qvel(trained[0].env))]:
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-4)


@pytest.mark.slow
def test_throughput_json_records_command_machine_and_rows(tmp_path):
    """The maze benchmark (cheap to compile) writes its rows next to the command and machine."""
    import json

    import pytest

    from benchmarks.bench import bench_throughput

    out = tmp_path / "b.json"
    res = bench_throughput("nav", ["dcob"], [2], 5, out)
    saved = json.loads(out.read_text())
    assert saved["rows"] == res["rows"] and saved["command"].startswith("python ") and "platform" in saved["machine"]
    (row,) = saved["rows"]
    assert row["batch"] == 2 and row["trainer_control_steps_per_s"] > 0 and row["raw_hold_control_steps_per_s"] > 0
    assert row["physics"] is None and row["n_substeps"] == 1 and "overhead_vs_replay" not in row  # no engine
    assert row["overhead_vs_hold"] == pytest.approx(row["raw_hold_control_steps_per_s"]
                                                    / row["trainer_control_steps_per_s"] - 1, abs=1e-4)
    with pytest.raises(ValueError, match="unknown baselines"):
        bench_throughput("nav", ["dcob"], [2], 5, None, baselines=("replay", "idle"))


def test_command_line_names_a_module_run_with_m(monkeypatch):
    main = types.ModuleType("__main__")
    main.__spec__ = types.SimpleNamespace(name="benchmarks.carry_memory")
    monkeypatch.setitem(sys.modules, "__main__", main)
    monkeypatch.setattr(sys, "argv", ["/x/benchmarks/carry_memory.py", "--out", "a b.json"])
    assert command_line() == "python -m benchmarks.carry_memory --out 'a b.json'"
    main.__spec__ = None  # run as a script (python scripts/bench.py ...)
    assert command_line() == "python /x/benchmarks/carry_memory.py --out 'a b.json'"


def test_slot_moves_variants_compute_the_same_decisions():
    """benchmarks.slot_moves times the same computation three ways: the state after the passes
    must not depend on how the slots were moved."""
    from benchmarks.slot_moves import chunk

    B, G = 6, 2
    theta = jax.random.normal(jax.random.PRNGKey(1), (B, 5, 4))
    phi = jax.random.uniform(jax.random.PRNGKey(2), (B, 4))
    out = {v: chunk(v, B, G)(theta + 0, theta * 0.1, phi) for v in ("gather", "unrolled", "loop")}
    for v in ("unrolled", "loop"):
        for a, b in zip(out["gather"], out[v]):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, err_msg=v)
    assert np.all(np.isfinite(np.asarray(out["gather"][0])))
    assert not np.allclose(np.asarray(out["gather"][0]), np.asarray(theta))  # the passes did update θ
