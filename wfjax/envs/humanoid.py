"""The 5-DoF humanoid (humanoid01) in MuJoCo: crawling and jumping (paper §VI; issues 3, 12).

Robot, drive, contact filter and tasks follow the authors' reference implementation (SkyAI), as
``docs/humanoid.md`` restates it (cited by section, ``docs/humanoid.md#drive``):

* 18 links / 17 hinges / free root (docs/humanoid.md#links, #joints, #sign-convention), MJCF
  ``wfjax/assets/humanoid01.xml``;
* 5-D command u = desired angles of (shoulder pitch, elbow, hip pitch, knee, ankle pitch) copied to
  both sides (docs/humanoid.md#drive), the other 7 joints PD-held at 0; PD law of eq. 29 (K_p, K_d,
  |ũ| ≤ ũ_max) as MuJoCo position actuators (kp, kv, forcerange) integrated with a clamp-aware ``implicitfast``
  step by one of two engines (:mod:`wfjax.envs.humanoid_physics`: MJX traced into the loop, or C
  MuJoCo's threaded batch through one callback per control step; ``physics=auto`` picks C MuJoCo on
  the CPU);
* state x of eq. 25 (docs/humanoid.md#state); C_p / C_d of eqs. 27–28;
* per-link floor contact through the 10 Hz second-order LPF, threshold 0.1, warm start
  (docs/humanoid.md#contact-filter);
* the task (crawl, jump or a task object of the same form, :mod:`wfjax.envs.humanoid_tasks`): named
  reward terms per physics step, its termination and its own state; ``reward_terms`` names them and
  the state keeps each term's episode sum (``state.terms``).

``step`` advances one 5 ms control step: the engine runs its ``n_sub`` physics steps, then per
substep the contact filter, the task's terms, their sum and its termination (``lax.scan``), the same
code for both engines and every task; then the time limit and the NaN guard.
"""

from __future__ import annotations

from typing import Any, ClassVar, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np

from wfjax.envs import humanoid_model as hm
from wfjax.envs import humanoid_physics as hp
from wfjax.envs import humanoid_tasks as ht
from wfjax.envs.options import HumanoidOptions
from wfjax.envs.base import (
    Capabilities,
    OUTCOME_FAILURE,
    OUTCOME_INVALID,
    OUTCOME_RUNNING,
    OUTCOME_TIMEOUT,
    episode_steps,
)

TASKS = tuple(ht.TASKS)  # the built-in humanoid tasks (wfjax.envs.humanoid_tasks)


class SubstepTorso(NamedTuple):
    """What a task reads of one physics substep besides the contacts."""

    z: jax.Array  # () torso COM height [m]
    vxy: jax.Array  # (2,) torso world velocity (x, y) [m/s]


@chex.dataclass
class HumanoidState:
    """Batched-friendly state of one learner's humanoid episode (all leaves float32/int32/bool)."""

    phys: Any  # the engine's physical state (mjx.Data or humanoid_physics.MjPhys)
    lpf_s1: jax.Array  # (18,) contact LPF first state (docs/humanoid.md#contact-filter)
    lpf_s2: jax.Array  # (18,) contact LPF output
    contact: jax.Array  # (18,) bool, filtered contact flags after the last physics step
    reward_sum: jax.Array  # () float32, sum of rewards of the episode so far
    terms: dict  # term name -> () float32, that reward term's sum over the episode so far
    steps: jax.Array  # () int32, control steps since reset
    done: jax.Array  # () bool, sticky
    terminal: jax.Array  # () bool, the episode ended in a terminal (failure) state
    outcome: jax.Array  # () int32, OUTCOME_* code
    invalid: jax.Array  # () bool, the simulation produced NaN/inf (episode ended, state frozen)
    task: dict  # the task's own state (wfjax.envs.humanoid_tasks), e.g. crawl: fall_armed; jump: head_hit, limb_hit


class Humanoid:
    """Crawling / jumping humanoid implementing :class:`wfjax.envs.base.Env`.

    Args:
      task: "crawl" or "jump" (docs/humanoid.md#crawl, #jump), or a task object of the same form
        (:mod:`wfjax.envs.humanoid_tasks`: its reward terms, termination and state).
      **options: the task.env options of :class:`~wfjax.envs.options.HumanoidOptions` (gains,
        physics_dt, solver iterations, contact options, max_time: each with its default and meaning
        there; docs/configuration.md lists them); max_time null: the task's (20 s crawl, 5 s jump).
      physics: "auto" (C MuJoCo on the CPU backend, MJX otherwise), "mujoco" or "mjx".
      physics_threads: C MuJoCo worker threads (0: the usable cores shared among JAX's CPU devices,
        :func:`~wfjax.envs.humanoid_physics.default_threads`, which :meth:`share_cores` refits to
        the devices a run trains on); results do not depend on it.
    The object is hashable by identity and holds the engine; close over it (do not pass it to jit).
    """

    q_dim: int = hm.Q_DIM
    obs_dim: int = hm.OBS_DIM
    control_dt: float = hm.CONTROL_DT
    capabilities: ClassVar[Capabilities] = Capabilities(renders_video=True, physics_engine=True)

    Options: ClassVar[type] = HumanoidOptions  # the task.env options (wfjax.envs.options)

    def __init__(self, task: Any = "crawl", physics: str = "auto", physics_threads: int = 0, **options):
        if isinstance(task, str):
            if task not in TASKS:
                raise ValueError(f"task must be one of {TASKS} or a task object "
                                 f"(wfjax.envs.humanoid_tasks), got {task!r}")
            task = ht.TASKS[task]()
        self.rules = task  # the task's terms, termination and state (wfjax.envs.humanoid_tasks)
        self.task = task.name
        self.reward_terms = tuple(task.reward_terms)
        self.name = f"humanoid_{task.name}"
        opts = HumanoidOptions(**options)  # an unknown keyword is a TypeError naming it
        self.config = opts.physics()
        max_time = opts.max_time
        self.n_sub = self.config.n_sub
        self.dt = self.config.dt
        if max_time is None:
            max_time = task.max_time
        self.max_steps = episode_steps(max_time, self.control_dt)

        self.engine = hp.make_physics(physics, self.config, physics_threads)
        self.physics = self.engine.name
        self.mj_model = hm.load_mj_model(self.config)  # for rendering and host-side tools
        m = self.mj_model
        self._qpos_adr = np.array([m.jnt_qposadr[m.joint(f"J{j}").id] for j in hm.LEFT_JOINTS], np.int32)
        self._dof_adr = np.array([m.jnt_dofadr[m.joint(f"J{j}").id] for j in hm.LEFT_JOINTS], np.int32)
        # device_put, not jnp.asarray: no XLA op (each a compile at start-up) for a host array
        self._coupling = jax.device_put(hm.coupling_matrix())
        self._cp = jax.device_put(hm.cp_selection_matrix())
        self._lpf_a = hm.lpf_coeff(self.dt)
        self._lpf_unit = hm.lpf_warm_unit(self.dt)
        # materialised by jit so that its arrays are committed like step outputs: a state from
        # reset() and one from step() then hit the same compiled step (one compilation).
        self._state0 = jax.jit(self._initial_state)()

    def share_cores(self, blocks: int) -> None:
        """Fit C MuJoCo's default threads (``physics_threads`` unset) to a run that steps ``blocks``
        blocks of learners at once, one Batch per block
        (:meth:`~wfjax.envs.humanoid_physics.MujocoPhysics.share_cores`); results do not depend on it."""
        self.engine.share_cores(blocks)

    @property
    def cpu_microbatch(self) -> int:
        """On the CPU, step at most this many learners at once (wfjax.core.batching; 0: no limit)."""
        return self.engine.cpu_microbatch

    # ------------------------------------------------------------------ interface
    @property
    def cp_matrix(self) -> jax.Array:
        """Ĉ_p (5, 21): C_p(x) = Ĉ_p x (eq. 27)."""
        return self._cp

    def cp(self, x: jax.Array) -> jax.Array:
        """C_p(x) = the five left joint angles (eq. 27; docs/humanoid.md#state idx 5..9)."""
        return x[..., 5:10]

    def cd(self, x: jax.Array) -> jax.Array:
        """C_d(x) = the five left joint rates (eq. 28; docs/humanoid.md#state idx 16..20)."""
        return x[..., 16:21]

    def reset(self, key: jax.Array) -> HumanoidState:
        """Standing start (deterministic: ``key`` is unused, docs/humanoid.md#initial-state)."""
        del key
        return self._state0

    def _initial_state(self) -> HumanoidState:
        z = jnp.zeros(hm.N_LINKS, jnp.float32)
        f = jnp.array(False)
        return HumanoidState(
            phys=self.engine.initial(),
            lpf_s1=z,
            lpf_s2=z,
            contact=jnp.zeros(hm.N_LINKS, bool),
            reward_sum=jnp.zeros((), jnp.float32),
            terms={n: jnp.zeros((), jnp.float32) for n in self.reward_terms},
            steps=jnp.zeros((), jnp.int32),
            done=f,
            terminal=f,
            outcome=jnp.array(OUTCOME_RUNNING, jnp.int32),
            invalid=f,
            task=self.rules.initial(),
        )

    def observe(self, state: HumanoidState) -> jax.Array:
        """x of eq. 25 (21-D float32, finite)."""
        x = hm.observe_state(self.qpos(state), self.qvel(state), self._qpos_adr, self._dof_adr)
        return jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)

    def qpos(self, state: HumanoidState) -> jax.Array:
        """MuJoCo positions (nq,) of the state (float32), e.g. for rendering."""
        return self.engine.qpos(state.phys)

    def qvel(self, state: HumanoidState) -> jax.Array:
        return self.engine.qvel(state.phys)

    def start_action(self, state: HumanoidState) -> HumanoidState:
        """The task's re-arm of "once per action" terms (crawl: the fall penalty; not after the episode has ended)."""
        return state.replace(task=self.rules.start_action(state.task, state.done))

    def command_to_ctrl(self, command: jax.Array) -> jax.Array:
        """17 PD targets from the 5-D command (docs/humanoid.md#drive)."""
        return self._coupling @ command

    def step(self, state: HumanoidState, command: jax.Array):
        """Advance one 5 ms control step; returns (state, reward, done, obs). Per physics substep:
        engine -> contact filter -> the task's reward terms -> their sum -> termination; then the
        time limit and the NaN guard."""
        command = self._check_command(command)
        phys, subs, ok = self.engine.advance(state.phys, self.command_to_ctrl(command))
        first_episode_step = state.steps == 0
        h = self.dt
        a = self._lpf_a
        u1, u2 = self._lpf_unit
        rules, names = self.rules, self.reward_terms

        def substep(c, xs):
            i, raw, sub = xs
            s1, s2, r_acc, rsum, sums, ts, fail = c
            warm = first_episode_step & (i == 0)
            s1 = jnp.where(warm, raw * u1, s1)
            s2 = jnp.where(warm, raw * u2, s2)
            s1, s2 = hm.lpf_update(s1, s2, raw, a)
            terms, ts = rules.terms(ts, s2 > hm.LPF_THRESHOLD, sub, h)
            r = ht.sum_terms(terms, names)
            rsum = rsum + r
            sums = {n: sums[n] + terms[n] for n in names}
            fail = fail | rules.ends(ts, rsum)
            return (s1, s2, r_acc + r, rsum, sums, ts, fail), None

        carry = (state.lpf_s1, state.lpf_s2, jnp.zeros((), jnp.float32), state.reward_sum, state.terms, state.task,
                 jnp.array(False))
        xs = (jnp.arange(self.n_sub), subs.raw, SubstepTorso(z=subs.z, vxy=subs.vxy))
        (s1, s2, reward, rsum, sums, ts, fail), _ = jax.lax.scan(substep, carry, xs)

        steps = state.steps + 1
        timeout = steps >= self.max_steps
        was_done = state.done
        ends_now = ~was_done & (fail | timeout)
        outcome = jnp.where(
            ends_now,
            jnp.where(fail, OUTCOME_FAILURE, OUTCOME_TIMEOUT),
            state.outcome,
        ).astype(jnp.int32)
        terminal = state.terminal | (ends_now & fail)
        done = was_done | fail | timeout

        # NaN/inf guard: freeze the learner on its last finite state and flag it (issue 3, item 10).
        finite = ok & jnp.isfinite(reward) & jnp.all(jnp.isfinite(s2))
        bad = state.invalid | ~finite
        new = HumanoidState(
            phys=phys,
            lpf_s1=s1,
            lpf_s2=s2,
            contact=s2 > hm.LPF_THRESHOLD,
            reward_sum=rsum.astype(jnp.float32),
            terms={n: v.astype(jnp.float32) for n, v in sums.items()},
            steps=steps.astype(jnp.int32),
            done=done,
            terminal=terminal,
            outcome=outcome,
            invalid=jnp.array(False),
            task=ts,
        )
        frozen = state.replace(
            steps=steps.astype(jnp.int32),
            done=jnp.array(True),
            terminal=jnp.where(state.invalid, state.terminal, False),
            outcome=jnp.array(OUTCOME_INVALID, jnp.int32),
            invalid=jnp.array(True),
        )
        new = jax.tree.map(lambda x, y: jnp.where(bad, x, y), frozen, new)
        reward = jnp.where(bad, 0.0, reward).astype(jnp.float32)
        obs = self.observe(new)
        return new, reward, new.done, obs

    # ------------------------------------------------------------------ helpers
    def _check_command(self, command) -> jax.Array:
        shape = getattr(command, "shape", None)
        dtype = getattr(command, "dtype", None)
        if shape != (self.q_dim,) or dtype is None or not jnp.issubdtype(dtype, jnp.floating):
            raise ValueError(
                f"{self.name}.step: command must have shape ({self.q_dim},) and a float dtype "
                f"(desired joint angles, docs/humanoid.md#drive); got shape {shape} dtype {dtype}"
            )
        return jnp.asarray(command, jnp.float32)

    def __repr__(self) -> str:
        c = self.config
        return (f"Humanoid(task={self.task!r}, gains={c.gains!r}, physics_dt={c.dt}, n_sub={self.n_sub}, "
                f"physics={self.physics!r})")
