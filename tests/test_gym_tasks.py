"""The MuJoCo tasks' bad input (issue 38): an unknown robot, a joint the model lacks or that has no
motor, a reward term that is not finite (at construction: one line naming it; during an episode:
the episode ends as invalid), gains out of range and gymnasium missing give one-line errors, in
Python and through the training command."""

from __future__ import annotations

import importlib.util

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wfjax.cli.train import train_main
from wfjax.envs import mujoco_task


def test_gymnasium_missing_is_one_line(monkeypatch, tmp_path, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "gymnasium" else real(name, *a))
    with pytest.raises(ImportError, match=r"gymnasium, which is not installed: pip install 'wfjax\[gym\]'"):
        mujoco_task.MujocoTask("hopper", physics="mujoco")
    assert train_main(["task=hopper", f"out={tmp_path / 'runs'}", "name=x", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: task=hopper: ") and "wfjax[gym]" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "runs").exists()


needs_gym = pytest.mark.skipif(importlib.util.find_spec("gymnasium") is None, reason="gymnasium not installed")


@needs_gym
@pytest.mark.parametrize("kwargs, words", [
    ({"robot": "ant"}, ["robot must be one of hopper, walker2d, halfcheetah", "'ant'"]),
    ({"joints": "thigh_joint,knee"}, ["joint 'knee' is not in hopper.xml", "its joints: rootx, rootz, rooty, thigh_joint"]),
    ({"joints": "rootx"}, ["joint 'rootx' of hopper.xml has no motor", "thigh_joint, leg_joint, foot_joint"]),
    ({"joints": "leg_joint,leg_joint"}, ["distinct joints"]),
    ({"kp": float("nan")}, ["kp must be finite", "nan"]),
    ({"kd": -1.0}, ["kd must be finite and >= 0", "-1.0"]),
    ({"clip": 0.0}, ["clip must be finite and in (0, 1]", "0.0"]),
    ({"max_steps": 0}, ["max_steps must be an integer 1 to"]),
    ({"terms": {"bad": lambda t: jnp.log(t.qpos[0] - 1.0)}}, ["reward term 'bad' must give a finite scalar", "nan"]),
    ({"terms": {"vec": lambda t: t.qpos}}, ["reward term 'vec' must give a finite scalar"]),
    ({"terms": {"oops": lambda t: t.nothing}}, ["reward term 'oops' fails on the initial state", "nothing"]),
])
def test_bad_options_are_one_line(kwargs, words):
    with pytest.raises(ValueError) as e:
        mujoco_task.MujocoTask(**{"physics": "mujoco", **kwargs})
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


@needs_gym
@pytest.mark.parametrize("args, words", [
    (["task=hopper", "task.env.joints=knee"], ["task.env: joint 'knee' is not in hopper.xml"]),
    (["task=walker2d", "task.env.kp=-5"], ["kp must be finite and >= 0"]),
    (["task=halfcheetah", "task.env.clip=2"], ["clip must be finite and in (0, 1]"]),
    (["task=hopper", "task.env.gains=paper"], ["unknown option 'task.env.gains'", "clip, joints, kd, kp, max_steps"]),
])
def test_bad_task_env_through_the_command(tmp_path, capsys, args, words):
    assert train_main(args + [f"out={tmp_path / 'runs'}", "name=x", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "runs").exists()


@needs_gym
def test_a_term_that_turns_non_finite_ends_the_episode_as_invalid():
    """Finite at the start, inf once the unpowered hopper has sunk below 1.2 m: that step ends the
    episode as invalid (OUTCOME_INVALID), its terms 0, the state frozen; never a NaN reward."""
    terms = {"sink": lambda t: jnp.where(t.qpos[1] < 1.2, jnp.inf, 1.0)}
    env = mujoco_task.MujocoTask("hopper", physics="mujoco", terms=terms)
    s0 = env.start_at(env._data0.qpos.astype(np.float32), np.zeros(env.nv, np.float32))

    def f(s, _):
        s2, t, done, _ = env.step_ctrl(s, jnp.zeros(env.nu, jnp.float32))
        return s2, (t["sink"], done, s2.outcome, s2.invalid, env.qpos(s2)[1])

    r, done, outcome, invalid, z = (np.asarray(a) for a in jax.jit(lambda s: jax.lax.scan(f, s, None, 60))(s0)[1])
    k = int(np.argmax(invalid))
    assert invalid[k] and 0 < k and (r[:k] == 1.0).all() and (r[k:] == 0.0).all() and np.isfinite(r).all()
    assert done[k:].all() and (outcome[k:] == 4).all()
    assert (z[k:] == z[k - 1]).all() and z[k - 1] >= 1.2  # frozen at the last finite state
