"""A pendulum swing-up, a task defined outside wfjax (docs/tasks.md).

Train it with DCOB from the command line, from the checkout's root (which puts ``examples`` on the
path)::

    python scripts/train.py task=examples.pendulum:Pendulum method=dcob seeds=4 episodes=300

or from Python with the same overrides. A pole of mass m and length l hangs from a motor whose torque
is limited to less than the torque of gravity at the horizontal, so the pole cannot be lifted
directly: it must be swung up by pumping, then held upright. The angle φ is measured from the
hanging position (φ = ±π: upright).

* Trajectory space Q: the normalised angle q = φ/π. A command is the desired q; the motor's torque is
  the PD law τ = clip(K_p (π q^d − φ) − K_d φ̇, ±τ_max) (the paper's eq. 29), integrated by
  semi-implicit Euler over ``n_sub`` substeps of a control step.
* State x = (φ/π, φ̇/(2π)); C_p(x) = x[0], C_d(x) = dq/dt = 2 x[1].
* Reward terms per second, times the substep: ``height`` = (1 − cos φ)/2 (0 hanging, 1 upright) and
  ``effort`` = −c (τ/τ_max)².
* The episode ends by the time limit (10 s), or (failure) when |φ| > ``max_turn``·π: the pole went
  over the top and on down the other side instead of being caught.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import chex
import jax
import jax.numpy as jnp
import numpy as np

from wfjax.envs.base import (Capabilities, OUTCOME_FAILURE, OUTCOME_INVALID, OUTCOME_RUNNING, OUTCOME_TIMEOUT,
                             episode_steps)


@chex.dataclass
class PendulumState:
    phi: jax.Array  # () angle from the hanging position [rad]
    omega: jax.Array  # () angular rate [rad/s]
    steps: jax.Array  # () int32, control steps since reset
    terms: dict  # term name -> () float32, its sum over the episode so far
    done: jax.Array  # () bool, sticky
    terminal: jax.Array  # () bool, ended in a failure state
    outcome: jax.Array  # () int32, OUTCOME_*
    invalid: jax.Array  # () bool, the simulation produced NaN/inf


@dataclasses.dataclass(frozen=True)
class Pendulum:
    """Pendulum swing-up implementing :class:`wfjax.envs.base.Env`; its fields are its options
    (``task.env.<field>=``)."""

    mass: float = 1.0  # [kg], at the tip
    length: float = 1.0  # [m]
    gravity: float = 9.8  # [m/s²]
    damping: float = 0.05  # viscous friction [1/s]
    max_torque: float = 5.0  # [N·m]; below m·g·l = 9.8: it must swing up
    kp: float = 20.0  # PD gains of the drive [N·m/rad], [N·m·s/rad]
    kd: float = 2.0
    effort_cost: float = 0.01  # weight of the effort term
    max_turn: float = 2.5  # failure when |φ| > max_turn·π (over the top and down the other side)
    start_noise: float = 0.05  # initial angle uniform in ±start_noise [rad]
    max_time: float = 10.0  # episode time limit [s]
    control_dt: float = 0.05  # [s]
    n_sub: int = 10  # integration substeps per control step

    name = "pendulum"
    obs_dim = 2
    q_dim = 1
    cpu_microbatch = 0  # no limit on the learners stepped at once
    capabilities: ClassVar[Capabilities] = Capabilities()
    reward_terms = ("height", "effort")
    # the task section of the config (what a task YAML file holds for a built-in task)
    defaults: ClassVar[dict] = {
        "seeds": 4, "episodes": 300, "chunk": 2000, "sync_actions": True,
        # 8 x 8 units over [-1.2, 1.2]² of x (angle up to 1.2 π, rate up to 2.4 π rad/s)
        "bf": {"kind": "grid", "seed": 0, "per_axis": 8, "low": -1.2, "high": 1.2, "std": 0.2},
        "learner": {"alpha0": 0.3, "alpha_min": 0.05, "tau0": 0.1, "tau_decay": 0.01},
        "per_method": {"dcob": {"intervals": [0.1, 0.3]}, "wfdcob": {"interval_ranges": [[0.05, 0.4]]},
                       "wf": {"wires": 20, "u_range": 0.3}},
    }

    def __post_init__(self):
        for name in ("mass", "length", "max_torque", "max_turn", "control_dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.n_sub >= 1:
            raise ValueError(f"n_sub must be >= 1, got {self.n_sub}")
        episode_steps(self.max_time, self.control_dt)

    @property
    def max_steps(self) -> int:
        return episode_steps(self.max_time, self.control_dt)

    @property
    def cp_matrix(self):
        return np.array([[1.0, 0.0]], np.float32)  # C_p(x) = x[0]

    def cp(self, x):
        return x[..., :1]

    def cd(self, x):
        return 2.0 * x[..., 1:]  # d(φ/π)/dt = φ̇/π = 2 · φ̇/(2π)

    def reset(self, key) -> PendulumState:
        f = jnp.bool_(False)
        phi = jax.random.uniform(key, (), jnp.float32, -self.start_noise, self.start_noise)
        return PendulumState(phi=phi, omega=jnp.float32(0), steps=jnp.int32(0),
                             terms={n: jnp.float32(0) for n in self.reward_terms}, done=f, terminal=f,
                             outcome=jnp.int32(OUTCOME_RUNNING), invalid=f)

    def observe(self, state: PendulumState):
        x = jnp.stack([state.phi / jnp.pi, state.omega / (2 * jnp.pi)])
        return jnp.nan_to_num(x.astype(jnp.float32), nan=0.0, posinf=0.0, neginf=0.0)

    def start_action(self, state):
        return state

    def _substep(self, c, _):
        phi, omega, target = c
        h = self.control_dt / self.n_sub
        tau = jnp.clip(self.kp * (target - phi) - self.kd * omega, -self.max_torque, self.max_torque)
        acc = (-self.gravity / self.length * jnp.sin(phi) - self.damping * omega
               + tau / (self.mass * self.length ** 2))
        omega = omega + h * acc
        phi = phi + h * omega
        terms = {"height": 0.5 * (1.0 - jnp.cos(phi)) * h,
                 "effort": -self.effort_cost * (tau / self.max_torque) ** 2 * h}
        return (phi, omega, target), terms

    def step(self, state: PendulumState, command):
        command = jnp.asarray(command)
        if command.shape != (1,) or not jnp.issubdtype(command.dtype, jnp.floating):
            raise ValueError(f"pendulum command must be a float array of shape (1,), got {command.dtype}{command.shape}")
        (phi, omega, _), per_sub = jax.lax.scan(self._substep, (state.phi, state.omega, jnp.pi * command[0]),
                                                None, length=self.n_sub)
        terms = {n: jnp.sum(v) for n, v in per_sub.items()}
        reward = terms["height"] + terms["effort"]
        steps = state.steps + 1
        fail = jnp.abs(phi) > self.max_turn * jnp.pi
        timeout = steps >= self.max_steps
        ends_now = ~state.done & (fail | timeout)
        finite = jnp.isfinite(phi) & jnp.isfinite(omega) & jnp.isfinite(reward)
        live = ~state.done & finite  # once the episode is over the pole is frozen
        new = state.replace(
            phi=jnp.where(live, phi, state.phi), omega=jnp.where(live, omega, state.omega), steps=steps,
            terms={n: state.terms[n] + jnp.where(live, terms[n], 0.0) for n in self.reward_terms},
            done=state.done | fail | timeout | ~finite, terminal=state.terminal | (ends_now & fail & finite),
            outcome=jnp.where(~finite & ~state.done, OUTCOME_INVALID,
                              jnp.where(ends_now, jnp.where(fail, OUTCOME_FAILURE, OUTCOME_TIMEOUT),
                                        state.outcome)).astype(jnp.int32),
            invalid=state.invalid | (~finite & ~state.done))
        reward = jnp.where(live, reward, 0.0).astype(jnp.float32)
        return new, reward, new.done, self.observe(new)
