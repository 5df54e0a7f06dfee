"""The environment interface shared by every task.

A task is a frozen, hashable ``Env`` object whose methods are pure functions of explicit state, so
that learners can ``vmap`` over them inside one compiled loop:

* ``reset(key) -> state``
* ``step(state, command) -> (state, reward, done, obs)``: advance one *control step* (0.01 s on the
  maze, 5 ms on the humanoid). ``command`` is the desired position ``q^d`` in the trajectory space
  :math:`\\mathcal{Q}` (paper §III-B); the task turns it into its control input with its own ``Ctrl``
  (eq. 21 on the maze, the PD law of eq. 29 on the humanoid). ``reward`` is the reward summed over
  the control step; ``done`` says that the episode has ended (terminal state or time limit).
* ``observe(state) -> x``: the learner's state vector (eq. 25 on the humanoid, (x1, x2) on the maze).
* ``cp(x)`` / ``cd(x)``: the extractors :math:`C_p`, :math:`C_d` of §III-B (b); ``cp_matrix`` is the
  constant matrix :math:`\\hat C_p` with ``cp(x) = cp_matrix @ x`` (footnote 1).
* ``start_action(state) -> state``: called when a new action starts, to re-arm "once per action"
  reward terms (identity where the task has none).
* ``reward_terms``: the names of the terms the reward is the sum of (may be empty); a task that names
  them keeps each one's sum over the episode so far in its state's ``terms`` dict (name -> () float32),
  which the evaluation reports (docs/tasks.md).

Every task state carries the fields of :class:`EpisodeFlags` (as attributes of the state dataclass):
``terminal`` (the episode ended in a terminal state, so V(x') = 0 by default), ``outcome`` (the
``OUTCOME_*`` code of the episode so far) and ``invalid`` (the simulation produced a non-finite value;
the episode is ended and the learner must not learn from it).

What a task can do beyond this interface, it declares in its class attribute ``capabilities``
(:class:`Capabilities`); callers branch on those, never on the task's name.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, NamedTuple, Protocol

import jax

OUTCOME_RUNNING = 0  # the episode has not ended
OUTCOME_TIMEOUT = 1  # ended by the time limit (truncation: bootstrap from V(x'))
OUTCOME_SUCCESS = 2  # ended in a goal state (maze: goal disc)
OUTCOME_FAILURE = 3  # ended in a failure state (maze: left the map; humanoid: fall / reward floor)
OUTCOME_INVALID = 4  # ended because the simulation produced NaN/inf
OUTCOME_DIVERGED = 5  # (logs only) the learner's update became non-finite in this episode; it was not played on

OUTCOME_NAMES = ("running", "timeout", "success", "failure", "invalid", "diverged")


MAX_STEPS = 2**31 - 1  # the step counters are int32


def episode_steps(max_time: float, control_dt: float) -> int:
    """The control steps of an episode of ``max_time`` seconds (a ValueError unless 1 to :data:`MAX_STEPS`)."""
    steps = round(max_time / control_dt) if max_time > 0 else 0
    if not 1 <= steps <= MAX_STEPS:
        raise ValueError(f"max_time must be 1 to {MAX_STEPS} control steps of {control_dt} s, got {max_time} s")
    return int(steps)


class EpisodeFlags(NamedTuple):
    """What the learner reads from a task state at a decision."""

    terminal: jax.Array
    outcome: jax.Array
    invalid: jax.Array


@dataclasses.dataclass(frozen=True)
class Capabilities:
    """What a task offers beyond :class:`Env` (a class attribute: known before an env is built)."""

    goal_state: bool = False  # episodes can end in a goal state (OUTCOME_SUCCESS), e.g. the maze's goal disc
    draws_map: bool = False  # x is a position on a 2-D map: greedy paths are drawn (map.png, eval-map.png)
    renders_video: bool = False  # has a MuJoCo model ``mj_model`` and ``qpos(state)``: episodes render to video
    physics_engine: bool = False  # steps a physics engine: ``physics`` (its name, chosen by ``physics=``), ``n_sub``,
    # ``share_cores(blocks)`` (fits its host threads to the run's mesh)
    joint_box: bool = False  # has ``joint_box()``: (low, high, dims) of the driven joints in x (bf kind joint_bubbles)


class Env(Protocol):
    """Structural type of a task (see the module docstring)."""

    name: str
    obs_dim: int  # dimension of x
    q_dim: int  # dimension of the trajectory space Q
    control_dt: float  # seconds per control step
    max_steps: int  # control steps per episode before the time limit
    capabilities: ClassVar[Capabilities]
    cpu_microbatch: int  # on the CPU, step at most this many learners at once (0: no limit; wfjax.core.batching)
    reward_terms: tuple[str, ...]  # the reward's named terms (empty: none); their episode sums in ``state.terms``

    @property
    def cp_matrix(self) -> jax.Array: ...

    def reset(self, key: jax.Array) -> Any: ...

    def step(self, state: Any, command: jax.Array) -> tuple[Any, jax.Array, jax.Array, jax.Array]: ...

    def observe(self, state: Any) -> jax.Array: ...

    def cp(self, x: jax.Array) -> jax.Array: ...

    def cd(self, x: jax.Array) -> jax.Array: ...

    def start_action(self, state: Any) -> Any: ...
