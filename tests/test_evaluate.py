"""Evaluation of saved runs and offscreen rendering (issue 5): greedy / Boltzmann roll-outs from a
checkpoint, the per-learner table and JSON, the maze path map, humanoid frames, video and strip."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from wfjax.cli import evaluate as ev
from wfjax.cli.config import ConfigError
from wfjax.cli.train import compose
from wfjax.train.rollout import episode, rollouts
from wfjax.cli.run import Run
from wfjax.train.trainer import Trainer
from _shared import shared_once


EPISODES, MAX_STEPS = "episodes=2", "max_steps=2000"  # one roll-out program for every evaluation


def _train(tmp):
    cfg = compose(["method=dcob", "seeds=2", "episodes=20", "chunk=100", "progress=false", f"out={tmp}", "name=r"])
    Run(cfg, tmp / "r").train(progress=False,
                              checkpoint={"every_episodes": 10, "every_chunks": 0, "keep": 3, "min_interval_s": 0})


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    return Run.from_dir(shared_once(tmp_path_factory, "eval-run", _train) / "r")


@pytest.mark.slow
def test_evaluate_cli_writes_table_json_and_map(nav_run, capsys):
    d = nav_run.dir
    assert ev.main([f"run={d}", EPISODES, "boltzmann=true", MAX_STEPS]) == 0
    out = capsys.readouterr().out
    assert "greedy policy" in out and "boltzmann policy" in out and "mean ret" in out
    res = json.loads((d / "evaluation.json").read_text())
    steps = nav_run.checkpoints(create=False).steps()
    assert res["step"] == steps[-1] and res["checkpoint_reason"] == "final"
    g, b = res["policies"]["greedy"], res["policies"]["boltzmann"]
    assert len(g["per_learner"]) == 2 and len(g["per_learner"][0]["returns"]) == 2
    # greedy policy on a deterministic start: every episode is the same
    for r in g["per_learner"]:
        assert r["std_return"] == 0.0 and 0.0 <= r["success_rate"] <= 1.0
    tau = nav_run.lcfg.tau0 * np.exp(-nav_run.lcfg.tau_decay * 20)
    assert np.allclose([r["tau"] for r in b["per_learner"]], tau, rtol=1e-5)
    assert (d / "eval-map.png").stat().st_size > 10_000


def test_evaluate_named_step(nav_run):
    steps = nav_run.checkpoints(create=False).steps()
    res = ev.evaluate(nav_run.dir, step=steps[-1], episodes=2, max_steps=2000, pictures=False)
    assert (nav_run.dir / f"evaluation-{steps[-1]}.json").is_file() and res["step"] == steps[-1]
    older = ev.evaluate(nav_run.dir, step=steps[0], episodes=2, max_steps=2000, pictures=False, write=False)
    assert older["step"] == steps[0] and older["episodes_trained"] < res["episodes_trained"]
    again = ev.evaluate(nav_run.dir, step=steps[-1], episodes=2, max_steps=2000, pictures=False, write=False)
    assert again["policies"] == res["policies"]  # deterministic


@pytest.mark.slow
def test_latest_returns_are_picked_on_the_devices_as_from_the_whole_table(nav_run):
    """The progress bar's mean recent return: each learner's return of its latest episode, picked on
    the devices (Run._latest_returns), equals the host-side pick from the whole return table."""
    for step in nav_run.checkpoints(create=False).steps():
        carry = nav_run.restore(step)[0]
        table, episode = np.asarray(carry[1].returns, np.float64), np.asarray(carry[0].episode)
        want = table[np.arange(nav_run.n), np.clip(episode - 1, 0, table.shape[1] - 1)]
        got = nav_run._latest_returns(carry)
        assert got.shape == (nav_run.n,) and (want != 0).all()
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_rollout_records_match_observations(nav_run):
    params = jax.tree.map(lambda a: np.asarray(a)[:1], nav_run.restore()[0][0].params)
    keys = jax.random.PRNGKey(3)[None, None]
    a = rollouts(nav_run.trainer, params, keys, 300, [0.05], observations=True)
    b = rollouts(nav_run.trainer, params, keys, 300, [0.05], observations=True, record=lambda s: s.pos)
    assert a.records is None and b.records.shape == a.observations.shape == (1, 1, 301, 2)
    for x, y in zip(a[:4], b[:4]):  # recording does not change the roll-out
        assert np.array_equal(x, y)
    assert np.allclose(b.records, b.observations)  # nav: observation == position


def test_map_rollout_compiled_ahead_is_the_same_program(nav_run):
    """map.png's greedy roll-out, compiled from abstract shapes in a background thread while
    training runs (Run.compile_map), gives exactly the episodes of the roll-out traced at the end."""
    carry = nav_run.restore()[0]
    params = jax.tree.map(lambda a: np.asarray(a)[: nav_run.n], carry[0].params)
    keys = nav_run.map_keys()
    ahead = rollouts(nav_run.trainer, params, keys, Run.MAP_STEPS, observations=True,
                     compiled=nav_run.compile_map(carry))
    plain = rollouts(nav_run.trainer, params, keys, Run.MAP_STEPS, observations=True)
    assert ahead.observations.shape == (nav_run.n, 1, Run.MAP_STEPS + 1, 2)
    for x, y in zip(ahead[:4], plain[:4]):
        assert np.array_equal(x, y)
    assert (plain.steps > 0).all()


@pytest.mark.slow
def test_rollouts_batch_the_single_episode(nav_run):
    """The batched, micro-batched roll-outs are per learner and episode the unbatched episode: the
    return is the sum of the rewards of its steps (the greedy path's reward summed by hand), and
    the state is frozen once it ended."""
    params = jax.tree.map(np.asarray, nav_run.restore()[0][0].params)
    keys = jax.vmap(lambda s: jax.vmap(lambda e: jax.random.PRNGKey(100 * s + e))(np.arange(3)))(np.arange(2))
    tr = nav_run.trainer
    many = rollouts(tr, params, keys, 400, observations=True)
    capped = rollouts(Trainer(tr.env, tr.aset, tr.lcfg, dataclasses.replace(tr.loop, microbatch=2)), params, keys,
                      400, observations=True)
    for x, y in zip(many[:4], capped[:4]):
        assert np.array_equal(x, y)
    for s in range(2):
        for e in range(3):
            one = jax.jit(lambda p, k: episode(tr, p, k, 400))(jax.tree.map(lambda a: a[s], params), keys[s, e])
            assert float(one.returns) == many.returns[s, e] and int(one.steps) == many.steps[s, e]
            assert np.array_equal(np.asarray(one.observations), many.observations[s, e])
            n = int(many.steps[s, e])
            xs = many.observations[s, e]
            assert np.all(xs[n + 1:] == xs[n])  # frozen after the end
            assert n == 400 or many.outcomes[s, e] != 0


@pytest.mark.parametrize("argv, msg", [
    (["episodes=2"], "missing run"),
    (["run=/nonexistent/run"], "does not exist"),
    (["run=X", "episodes=0"], "episodes must be >= 1"),
    (["run=X", "boltzmann=maybe"], "true or false"),
    (["run=X", "colour=red"], "unknown option 'colour'; valid keys at top level: boltzmann, episode, episodes, fps, "
                              "list_checkpoints, max_steps, pictures, run, seed, step, video, video_format"),
    (["run=X", "episode=-1"], "episode must be >= 0, got -1"),
    (["run=X", "episodes"], "arguments must be key=value overrides, got 'episodes'"),
    (["run=X", "video_format=avi"], "video_format must be gif or mp4, got 'avi'"),
    (["run=X", "step=-1"], "step must be >= 0, got -1"),
    (["run=X", "max_steps=2.5"], "max_steps must be an integer or null, got 2.5"),
])
def test_bad_arguments_are_one_line_errors(argv, msg, capsys):
    assert ev.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and msg in err and len(err.splitlines()) == 1


def test_a_bare_run_folder_points_to_its_key(tmp_path, capsys):
    assert ev.main([str(tmp_path)]) == 2
    assert f"got '{tmp_path}' (a folder: run={tmp_path}?)" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=re.escape(f"(a folder: resume={tmp_path}?)")):
        compose([str(tmp_path)])
    with pytest.raises(ConfigError, match=r"got 'no_such_folder'$"):
        compose(["no_such_folder"])


def test_missing_step_and_video_on_nav(nav_run, capsys):
    assert ev.main([f"run={nav_run.dir}", "step=99999"]) == 2
    assert "missing" in capsys.readouterr().err
    assert ev.main([f"run={nav_run.dir}", "episodes=1", "max_steps=10", "video=0"]) == 2
    assert "humanoid" in capsys.readouterr().err


def test_episodes_that_cannot_fit_the_host_memory_are_a_one_line_error(nav_run, capsys, monkeypatch):
    """Every episode's return is kept (and written): far too many episodes would run for hours and
    then exhaust the memory, so they are refused first, with the number that fits."""
    import wfjax.train.batch as run_mod

    n, per = nav_run.n, ev.BYTES_PER_EPISODE
    monkeypatch.setattr(run_mod, "host_memory", lambda: 1000 * n * 2 * per)  # room for 1000 episodes, 2 policies
    assert ev.main([f"run={nav_run.dir}", "episodes=1001", "boltzmann=true"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"episodes=1001 for {n} learners (2 policies)" in err, err
    assert "use at most 1000 episodes" in err
    ev.check_memory(n, 1000, 2)  # what fits passes
    ev.check_memory(n, 2000, 1)  # one policy: twice the episodes
    monkeypatch.setattr(run_mod, "host_memory", lambda: None)  # unknown: not checked
    ev.check_memory(n, 10**9, 2)


# PyOpenGL without libEGL fails inside ``import mujoco`` with an AttributeError when MUJOCO_GL=egl
# (seen on the GPU machines): simulated by making the import of mujoco.egl raise it.
_NO_EGL = """
import runpy, sys
class NoEGL:
    def find_spec(self, name, path=None, target=None):
        if name == "mujoco.egl":
            raise AttributeError("'NoneType' object has no attribute 'eglQueryString'")
sys.meta_path.insert(0, NoEGL())
sys.argv = ["evaluate.py", "run=/nonexistent/run"]
try:
    runpy.run_path(SCRIPT, run_name="__main__")
except SystemExit as e:
    assert e.code == 2, e.code
import mujoco  # would fail had the script forced MUJOCO_GL=egl
print("ok", mujoco.__version__)
"""


def test_evaluate_script_needs_no_gl_without_video():
    """Evaluating without video= must work where no GL backend exists: the script does not force
    MUJOCO_GL, so ``import mujoco`` (the env) does not load EGL."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "evaluate.py"
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", f"SCRIPT = {str(script)!r}" + _NO_EGL], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr[-2000:]
    assert "error: " in out.stderr and "Traceback" not in out.stderr


def test_missing_gl_backend_is_a_one_line_error(monkeypatch):
    from wfjax.io import render

    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setitem(sys.modules, "mujoco.egl", None)  # the import of the backend fails
    with pytest.raises(render.RenderError, match="backend 'egl' unavailable") as e:
        render.gl_backend()
    assert len(str(e.value).splitlines()) == 1
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(render.RenderError, match="not supported here; use egl or osmesa"):
        render.gl_backend()


def test_render_humanoid_frames_video_and_strip(tmp_path):
    """Offscreen rendering of humanoid poses (C MuJoCo; the backend chosen by wfjax.io.render even
    when MuJoCo was imported without MUJOCO_GL), without an MJX roll-out."""
    from wfjax.io import render
    from wfjax.envs.humanoid_model import PhysicsConfig, load_mj_model

    model = load_mj_model(PhysicsConfig())
    import mujoco

    d = mujoco.MjData(model)
    q0 = d.qpos.copy()
    qpos = np.repeat(q0[None], 6, 0)
    qpos[:, 0] = np.linspace(0, 0.3, 6)  # slide the root forward
    model.vis.global_.offwidth = 120  # narrower than the frames: render_frames must widen its own copy
    lights, offwidth = model.light_mode.copy(), model.vis.global_.offwidth
    try:
        frames = render.render_frames(model, qpos, width=160, height=120)
    except render.RenderError as e:
        pytest.skip(f"no offscreen GL here: {e}")
    assert frames.shape == (6, 120, 160, 3) and frames.dtype == np.uint8 and frames.std() > 1
    np.testing.assert_array_equal(model.light_mode, lights)  # the caller's model is not changed
    assert model.vis.global_.offwidth == offwidth
    far = render.render_frames(model, np.stack([q0, q0 + np.eye(len(q0))[0] * 4.0]), width=160, height=120)
    assert far[1].mean() > 0.9 * far[0].mean()  # 4 m from the origin the robot is lit as at the start
    gif = render.write_video(frames, tmp_path / "v.gif", fps=20)
    from PIL import Image

    assert Image.open(gif).n_frames == 6
    strip = render.frame_strip(frames, np.arange(6) * 0.05, tmp_path / "s.png", count=4, title="t")
    assert strip.stat().st_size > 1000
    with pytest.raises(render.RenderError, match="qpos must have shape"):
        render.render_frames(model, qpos[:, :3])


# -- checkpoints by episode (issue 36) --------------------------------------------------------------
def test_checkpoints_are_listed_and_picked_by_episode(nav_run, capsys):
    """The listing gives each step's episodes (its meta's episodes_min/max); episode=N evaluates the
    first checkpoint whose slowest learner had done at least N episodes."""
    ckpts = nav_run.checkpoints(create=False)
    steps = ckpts.steps()
    held = {s: ckpts.read_meta(s)["episodes_min"] for s in steps}
    assert len(steps) >= 2 and sorted(held.values()) == list(held.values())
    rows = ev.list_checkpoints(nav_run.dir)
    assert [(r["step"], r["episodes_min"]) for r in rows] == list(held.items())
    assert ev.main([f"run={nav_run.dir}", "list_checkpoints=true"]) == 0
    out = capsys.readouterr().out.splitlines()
    listed = [line.split()[:2] for line in out[2:]]
    assert [int(s) for s, _ in listed] == steps
    assert [int(e.split("-")[0]) for _, e in listed] == list(held.values())
    first, last = steps[0], steps[-1]
    assert ev.step_for_episode(nav_run.dir, held[first]) == first
    assert ev.step_for_episode(nav_run.dir, held[first] + 1) == steps[1]
    assert ev.step_for_episode(nav_run.dir, 0) == first
    res = ev.evaluate(nav_run.dir, episode=held[last], episodes=2, max_steps=2000, pictures=False, write=False)
    assert res["step"] == last and min(res["episodes_trained"]) >= held[last]
    with pytest.raises(ev.EvaluationError, match=rf"episode={held[last] + 1}: no checkpoint .* {held[last]} \(step {last}\)"):
        ev.step_for_episode(nav_run.dir, held[last] + 1)
    assert ev.main([f"run={nav_run.dir}", "episode=1", f"step={first}"]) == 2
    assert "give one of them" in capsys.readouterr().err


@pytest.mark.slow
def test_greedy_evaluation_says_it_is_deterministic(nav_run):
    res = ev.evaluate(nav_run.dir, episodes=2, max_steps=2000, pictures=False, write=False, boltzmann=True)
    assert res["policies"]["greedy"]["identical_episodes"] is True  # a deterministic start and a greedy policy
    text = ev.format_table(res)
    greedy_head = next(line for line in text.splitlines() if line.startswith("greedy policy"))
    assert "deterministic" in greedy_head and "std is 0" in greedy_head
    b = res["policies"]["boltzmann"]
    assert b["identical_episodes"] == all(len(set(r["returns"])) == 1 for r in b["per_learner"])
    assert "success" in text  # the maze has a goal state: a success column
    one = ev.evaluate(nav_run.dir, episodes=1, max_steps=2000, pictures=False, write=False)
    assert one["policies"]["greedy"]["identical_episodes"] is False  # one episode: nothing to compare
