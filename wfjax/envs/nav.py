"""The 2-D navigation maze of paper §V-A (Yamaguchi et al. 2009; reference map 0).

State x = (x1, x2) ∈ [−1, 1]²; the control input is the displacement per δt = 0.01 s step, its norm
capped at 0.03. An outward radial wind adds 0.01 per step for 0.5 ≤ r < 1 and 0.08 for r ≥ 1. Ten
wall segments cannot be crossed: a move that would cross a wall is projected onto the wall's
direction (the robot slides along it); a projected move that would still cross a wall is cancelled.
Rewards per step: −25·|u|²·δt; +1 (once) on entering the goal disc |x − (0.75, 0)| < 0.15, which
ends the episode; −0.5 (once) on leaving the map, which ends the episode; 100 s time limit.

Ctrl of eq. (21): the control input is q^d − x, so a command is the desired next position.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import chex
import jax
import jax.numpy as jnp
import numpy as np

from .options import NavOptions
from .base import Capabilities, OUTCOME_FAILURE, OUTCOME_RUNNING, OUTCOME_SUCCESS, OUTCOME_TIMEOUT, episode_steps

# Wall segments (x1a, x2a, x1b, x2b) of the reference's map 0.
WALLS = np.array(
    [
        [-0.70, 1.00, -0.70, 0.25],
        [-0.80, 0.00, -0.40, 0.00],
        [-0.40, 0.00, -0.40, 0.50],
        [-0.50, -0.50, -0.10, -0.15],
        [-0.10, -0.15, -0.10, 0.50],
        [-0.10, 0.50, 0.10, 0.50],
        [0.10, 0.50, 0.10, -1.00],
        [0.40, 0.50, 0.40, -0.30],
        [0.40, -0.30, 0.60, 0.20],
        [0.60, 0.20, 0.60, 1.00],
    ],
    np.float32,
)


@chex.dataclass
class NavState:
    pos: jax.Array  # (2,)
    t: jax.Array  # control steps taken
    goal_given: jax.Array  # the +1 has been paid this episode
    out_given: jax.Array  # the −0.5 has been paid this episode
    terminal: jax.Array
    outcome: jax.Array
    invalid: jax.Array


def crosses(p, q, walls):
    """Whether segment p→q touches or crosses each wall (an exact zero counts as touching; a
    collinear move only touches where the segments' boxes overlap)."""
    a, b = walls[:, :2], walls[:, 2:]

    def side(o, d, r):  # sign of the z of (d − o) × (r − o)
        return jnp.sign((d[..., 0] - o[..., 0]) * (r[..., 1] - o[..., 1]) - (d[..., 1] - o[..., 1]) * (r[..., 0] - o[..., 0]))

    def overlap(k):
        return (jnp.maximum(p[k], q[k]) >= jnp.minimum(a[:, k], b[:, k])) & \
            (jnp.maximum(a[:, k], b[:, k]) >= jnp.minimum(p[k], q[k]))

    s1 = side(a, b, p[None]) * side(a, b, q[None])
    s2 = side(p[None], q[None], a) * side(p[None], q[None], b)
    return (s1 <= 0) & (s2 <= 0) & overlap(0) & overlap(1)


def wall_effect(pos, dx, walls):
    """Slide along the first wall crossed by pos→pos+dx; cancel the move if the slid move still
    touches a wall."""
    hit = crosses(pos, pos + dx, walls)
    first = jnp.argmax(hit)
    w = walls[first]
    direc = w[2:] - w[:2]
    direc = direc / jnp.linalg.norm(direc)
    slid = jnp.dot(dx, direc) * direc
    again = jnp.any(crosses(pos, pos + slid, walls))
    dx_new = jnp.where(again, jnp.zeros_like(dx), slid)
    return jnp.where(jnp.any(hit), dx_new, dx)


def wind(pos, r1=0.5, r2=1.0, f1=0.01, f2=0.08):
    """Outward radial wind displacement per step at pos."""
    r = jnp.linalg.norm(pos)
    f = jnp.where(r >= r2, f2, jnp.where(r >= r1, f1, 0.0))
    return jnp.where(r > 0, pos / jnp.maximum(r, 1e-12) * f, jnp.zeros_like(pos))


@dataclasses.dataclass(frozen=True)
class Navigation(NavOptions):
    """The maze task (see module docstring). Implements :class:`wfjax.envs.base.Env`; its options
    (``task.env``) are the fields of :class:`~wfjax.envs.options.NavOptions`."""

    control_dt: float = 0.01

    Options: ClassVar[type] = NavOptions
    name = "nav"
    obs_dim = 2
    q_dim = 2
    capabilities: ClassVar[Capabilities] = Capabilities(goal_state=True, draws_map=True)
    cpu_microbatch = 0  # no limit on the learners stepped at once (wfjax.core.batching)
    reward_terms = ()  # the maze reports no reward terms

    def __post_init__(self):
        for name in ("goal_radius", "max_power"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("start", "goal"):  # a start outside ends every episode at once; a goal outside is never reached
            if not all(abs(float(c)) <= 1.0 for c in getattr(self, name)):
                raise ValueError(f"{name} must lie in the map [-1, 1]², got {list(getattr(self, name))}")
        episode_steps(self.max_time, self.control_dt)

    @property
    def max_steps(self) -> int:
        return episode_steps(self.max_time, self.control_dt)

    @property
    def cp_matrix(self):
        return np.eye(2, dtype=np.float32)  # C_p(x) = x (eq. 19)

    @property
    def cd_matrix(self):
        return np.zeros((2, 2), np.float32)  # C_d(x) = 0 (eq. 20)

    @property
    def wall_array(self):
        return WALLS if self.walls else WALLS[:0]

    def reset(self, key):
        f, b = jnp.bool_(False), jnp.int32
        return NavState(pos=jnp.asarray(self.start, jnp.float32), t=b(0), goal_given=f, out_given=f,
                        terminal=f, outcome=b(OUTCOME_RUNNING), invalid=f)

    def observe(self, state):
        return state.pos

    def cp(self, x):
        return x

    def cd(self, x):
        return jnp.zeros_like(x)

    def start_action(self, state):
        return state

    def move(self, pos, u):
        """One world step: cap |u|, add the wind, apply the walls. Returns (new pos, capped u)."""
        norm = jnp.linalg.norm(u)
        u = jnp.where(norm > self.max_power, u / jnp.maximum(norm, 1e-12) * self.max_power, u)
        dx = u + wind(pos, f1=self.wind1, f2=self.wind2)
        if self.wall_array.shape[0]:
            dx = wall_effect(pos, dx, jnp.asarray(self.wall_array))
        return pos + dx, u

    def step(self, state, command):
        command = jnp.asarray(command)
        if command.shape != (2,) or not jnp.issubdtype(command.dtype, jnp.floating):
            raise ValueError(f"nav command must be a float array of shape (2,), got {command.dtype}{command.shape}")
        u = command - state.pos  # Ctrl of eq. (21)
        pos, u = self.move(state.pos, u)
        reward = self.step_cost * jnp.sum(u * u) * self.control_dt
        out = jnp.any(jnp.abs(pos) > 1.0)
        in_goal = jnp.linalg.norm(pos - jnp.asarray(self.goal)) < self.goal_radius
        new_out = out & ~state.out_given
        new_goal = in_goal & ~state.goal_given & ~state.out_given
        reward = reward + jnp.where(new_out, self.exit_penalty, 0.0) + jnp.where(new_goal, self.goal_reward, 0.0)
        t = state.t + 1
        ended = state.outcome != OUTCOME_RUNNING
        outcome = jnp.where(
            ended, state.outcome,
            jnp.where(new_out, OUTCOME_FAILURE,
                      jnp.where(new_goal, OUTCOME_SUCCESS,
                                jnp.where(t >= self.max_steps, OUTCOME_TIMEOUT, OUTCOME_RUNNING))))
        state = state.replace(
            pos=pos, t=t, goal_given=state.goal_given | new_goal, out_given=state.out_given | new_out,
            terminal=(outcome == OUTCOME_SUCCESS) | (outcome == OUTCOME_FAILURE), outcome=outcome.astype(jnp.int32))
        return state, reward, outcome != OUTCOME_RUNNING, pos
