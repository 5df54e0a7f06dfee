"""The learner axis over devices (wfjax.train.sharding, Run padding): the padding arithmetic of
``learner_mesh``, a run sharded over two (forced host) CPU devices and padded is identical to the
unsharded run, and the one-line errors for uneven batches without padding and for too many devices.

Multi-device checks run in subprocesses, since XLA_FLAGS must be set before jax is imported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest

from wfjax.train import sharding
from _shared import shared_once  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TWO_DEVICES = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu"}


def two_device_env() -> dict:
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env.update(TWO_DEVICES)
    return env


SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import jax
    import numpy as np
    from wfjax.train import sharding
    from wfjax.cli.train import compose
    from wfjax.cli.run import Run

    out = Path(sys.argv[1])
    res = {"devices": len(jax.devices()), "mesh": []}
    for n in range(1, 8):
        for d in (None, 1, 2):
            for pad in (True, False):
                try:
                    mesh, padded = sharding.learner_mesh(n, d, pad)
                    res["mesh"].append([n, d, pad, padded, int(mesh.devices.size), list(mesh.axis_names), None])
                except sharding.ShardingError as e:
                    res["mesh"].append([n, d, pad, None, None, None, str(e)])
    for name, extra in (("sharded", []), ("single", ["devices=1"])):
        args = ["seeds=3", "episodes=20", "chunk=50", "progress=false", f"out={out}", f"name={name}"]
        run = Run(compose(args + extra), out / name)
        run.train(progress=False)
        L, rec = run.carry
        res[name] = {"n": run.n, "n_padded": run.n_padded, "mesh_devices": int(run.mesh.devices.size),
                     "cpu_devices": run.resolved["cpu_devices"],
                     "carry_devices": len(rec.returns.sharding.device_set),
                     "leaf_devices": sorted({len(x.sharding.device_set) for x in jax.tree.leaves(run.carry)})}
        np.savez(out / name / "carry.npz", returns=np.asarray(rec.returns), lengths=np.asarray(rec.lengths),
                 outcomes=np.asarray(rec.outcomes), episode=np.asarray(L.episode), env_steps=np.asarray(L.env_steps))
    (out / "result.json").write_text(json.dumps(res))
""")


@pytest.fixture(scope="module")
def two_device_runs(tmp_path_factory):
    def build(path):
        p = subprocess.run([sys.executable, "-c", SCRIPT, str(path)], capture_output=True, text=True,
                           env=two_device_env(), cwd=REPO, timeout=400)
        assert p.returncode == 0, p.stderr[-4000:]

    path = shared_once(tmp_path_factory, "wfjax-sharding-runs", build)
    res = json.loads((path / "result.json").read_text())
    return path, res, {k: dict(np.load(path / k / "carry.npz")) for k in ("sharded", "single")}


@pytest.mark.slow
def test_learner_mesh_padding_arithmetic(two_device_runs):
    _, res, _ = two_device_runs
    assert res["devices"] == 2
    for n, d, pad, padded, mesh_size, axes, err in res["mesh"]:
        dd = min(2, n) if d is None else d  # by default at most one device per learner
        expected = -(-n // dd) * dd
        if pad or expected == n:
            assert err is None, (n, d, pad, err)
            assert padded == expected and padded % dd == 0 and padded - n < dd, (n, d, pad, padded)
            assert mesh_size == dd and axes == ["learners"]
        else:
            assert padded is None and f"{n} learners" in err and f"{dd} devices" in err and "pad=true" in err, err
            assert "\n" not in err


def test_learner_mesh_on_this_process():
    visible = len(jax.devices())
    mesh, padded = sharding.learner_mesh(5)
    assert mesh.devices.size == min(visible, 5) and padded == -(-5 // min(visible, 5)) * min(visible, 5)
    mesh, padded = sharding.learner_mesh(5, 1, pad=False)
    assert padded == 5 and mesh.devices.size == 1
    with pytest.raises(sharding.ShardingError, match=rf"devices={visible + 1}.*only {visible}.*"
                                                     rf"xla_force_host_platform_device_count={visible + 1}"):
        sharding.learner_mesh(5, visible + 1)


def test_recorded_cpu_devices_are_the_meshs_and_none_off_the_cpu():
    from types import SimpleNamespace

    mesh, _ = sharding.learner_mesh(5)
    assert sharding.cpu_devices_of(mesh) == mesh.devices.size
    gpus = SimpleNamespace(devices=np.array([SimpleNamespace(platform="gpu")] * 2))
    assert sharding.cpu_devices_of(gpus) is None


@pytest.mark.slow
def test_sharded_padded_run_equals_unsharded(two_device_runs):
    path, res, runs = two_device_runs
    sh, single = res["sharded"], res["single"]
    assert sh["n"] == 3 and sh["n_padded"] == 4 and sh["mesh_devices"] == 2
    assert sh["carry_devices"] == 2 and sh["leaf_devices"] == [2], sh  # really split over both devices
    assert single["n_padded"] == 3 and single["mesh_devices"] == 1 and single["carry_devices"] == 1
    assert (sh["cpu_devices"], single["cpu_devices"]) == (2, 1)  # what config.yaml records: the mesh's CPU devices
    a, b = runs["sharded"], runs["single"]
    for k in ("returns", "lengths", "outcomes", "episode", "env_steps"):
        np.testing.assert_array_equal(a[k][:3], b[k], err_msg=k)
    # the padding learner started finished: it never stepped nor logged an episode
    assert a["episode"][3] == 20 and a["env_steps"][3] == 0 and not a["lengths"][3].any()
    # the run folder holds the real learners only
    for name in ("sharded", "single"):
        header = (path / name / "returns.csv").read_text().splitlines()[0]
        assert header == "episode,learner0,learner1,learner2", header
        assert json.loads((path / name / "summary.json").read_text())["learners"] == 3
    assert (path / "sharded" / "returns.csv").read_text() == (path / "single" / "returns.csv").read_text()


@pytest.mark.parametrize("args, words", [
    (["seeds=3", "pad=false"], ["3 learners", "2 devices", "pad=true"]),
    (["seeds=3", "devices=4"], ["devices=4", "only 2", "xla_force_host_platform_device_count=4"]),
])
def test_sharding_errors_are_one_line(tmp_path, args, words):
    out = tmp_path / "runs"
    p = subprocess.run([sys.executable, str(REPO / "scripts" / "train.py"), *args, f"out={out}", "name=x",
                        "progress=false"], capture_output=True, text=True, env=two_device_env(), cwd=REPO, timeout=120)
    assert p.returncode == 2, (p.returncode, p.stderr[-3000:])
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()


@pytest.mark.slow
def test_a_sharded_run_evaluates_and_resumes_in_fresh_processes(two_device_runs, tmp_path):
    """The run's config.yaml records its CPU device count, and evaluation splits the CPU the same way
    (the checkpoint holds the batch padded to it: 3 learners on 2 devices, 4). cpu_devices= may
    change on resume: the batch is re-padded to the new count (1 device: 3), and the learners go on
    as if nothing had happened (the uninterrupted runs of the fixture, on 2 devices and on 1)."""
    from wfjax.io.checkpoint import Checkpoints

    path, _, _ = two_device_runs
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JAX_PLATFORMS"] = "cpu"
    run = tmp_path / "r"

    def script(name, *args):
        p = subprocess.run([sys.executable, str(REPO / "scripts" / name), *args],
                           capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
        assert p.returncode == 0, p.stderr[-3000:]
        return p

    script("train.py", "seeds=3", "episodes=20", "chunk=50", "cpu_devices=2", "time_limit_s=1e-9",
           f"out={tmp_path}", "name=r", "progress=false")
    assert json.loads((run / "summary.json").read_text())["stopped_by_time_limit"] is True
    assert "cpu_devices: 2\n" in (run / "config.yaml").read_text()
    assert Checkpoints(run, create=False).stored_batch(1) == 4
    script("evaluate.py", f"run={run}", "episodes=1")
    ev = json.loads((run / "evaluation.json").read_text())
    assert ev["learners"] == 3 and len(ev["policies"]["greedy"]["per_learner"]) == 3
    p = script("train.py", f"resume={run}", "cpu_devices=1", "progress=false")
    assert "from checkpoint step 1 " in p.stderr, p.stderr[-2000:]
    ckpts = Checkpoints(run, create=False)
    assert ckpts.stored_batch(ckpts.latest()) == 3 and "cpu_devices: 1\n" in (run / "config.yaml").read_text()
    for name in ("returns", "lengths", "outcomes"):
        assert (run / f"{name}.csv").read_text() == (path / "single" / f"{name}.csv").read_text(), name
    # both steps, stored with 4 and with 3 learners, restore into this process's batch (re-padding
    # at least one of them), with the episodes the run had logged by then
    from wfjax.cli.run import Run

    again = Run.from_dir(run)
    final = np.loadtxt(run / "returns.csv", delimiter=",", skiprows=1)[:, 1:].T  # learners × episodes
    assert ckpts.steps()[0] == 1 and len(ckpts.steps()) == 2
    for step in ckpts.steps():
        carry, meta, _ = again.restore(step)
        returns = np.asarray(carry.records.returns)
        assert returns.shape[0] == again.n_padded, (step, returns.shape)
        k = meta["episodes_min"]
        assert k >= 1
        np.testing.assert_allclose(returns[:3, :k], final[:, :k], rtol=1e-5, atol=1e-6, err_msg=str(step))
