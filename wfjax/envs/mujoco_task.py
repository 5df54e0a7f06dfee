"""A generic MuJoCo task: any MJCF with motor actuators, driven by DCOB through a PD law (issue 38).

A task is a :class:`Robot`: the MJCF (here one of the locomotion models shipped with the optional
``gymnasium`` package, loaded from its installed assets at run time), the physics steps per
control step, the joints DCOB drives, the observation, a dict of named reward terms, a "healthy"
test (termination) and the reset noise. :class:`MujocoTask` turns it into a
:class:`wfjax.envs.base.Env` stepped by either engine of :mod:`wfjax.envs.humanoid_physics`
(C MuJoCo's batch through the FFI handler on the CPU, MJX otherwise) inside the compiled loop.

Drive. DCOB's command is the desired position q^d of the driven joints (paper §III-B: the cubic
trajectory towards the action's target q_trg, eqs. 9-10). Once per control step the PD law (the
form of eq. 29)

    u_j = clip((K_p (q^d_j − q_j) − K_d q̇_j) / g_j, c · ctrlrange_j)

maps it to the command u_j of joint j's motor (g_j: the motor's gear, so K_p, K_d are in N·m per rad
and per rad/s; c: the ``clip`` fraction of the actuator's ctrlrange); u is held for the control
step, as an action of a Gymnasium environment is held for its ``frame_skip`` physics steps.
Motors of joints that are not driven get 0. :meth:`MujocoTask.step_ctrl` takes the motor
commands u directly (the Gymnasium action; the oracle tests use it).

The three robots (:data:`ROBOTS`) reproduce Gymnasium's v5 environments Hopper-v5, Walker2d-v5 and
HalfCheetah-v5 with their default arguments: observation (positions without the root x, velocities,
clipped to ±10 on the hopper and walker), reward terms ``reward_forward`` (forward velocity
(x' − x)/Δt), ``reward_survive`` (healthy reward), ``reward_ctrl`` (−w Σ u²), termination when
unhealthy, the 1000-step limit and the reset noise (docs/gym_tasks.md).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Any, Callable, ClassVar, NamedTuple

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from wfjax.envs import humanoid_physics as hp
from wfjax.envs.options import MujocoTaskOptions
from wfjax.envs.base import (
    Capabilities,
    MAX_STEPS,
    OUTCOME_FAILURE,
    OUTCOME_INVALID,
    OUTCOME_RUNNING,
    OUTCOME_TIMEOUT,
)

EXTRA = "gym"  # the optional extra that installs gymnasium (pyproject.toml)


class Transition(NamedTuple):
    """What a reward term or the healthy test sees of one control step (float32)."""

    qpos_before: jax.Array  # (nq,) positions at the start of the control step
    qpos: jax.Array  # (nq,) positions at its end
    qvel: jax.Array  # (nv,) velocities at its end
    ctrl: jax.Array  # (nu,) the motor commands held over the step
    dt: float  # the control step [s]


Term = Callable[[Transition], jax.Array]


# ------------------------------------------------------------------ reward terms and health tests
def forward_reward(weight: float) -> Term:
    """``weight`` × the root's forward velocity over the control step, (x' − x)/Δt (qpos[0]: root x)."""
    return lambda t: weight * (t.qpos[0] - t.qpos_before[0]) / t.dt


def healthy_reward(value: float, healthy: Callable[[jax.Array, jax.Array], jax.Array]) -> Term:
    """``value`` while the robot is healthy at the end of the control step."""
    return lambda t: value * healthy(t.qpos, t.qvel).astype(jnp.float32)


def ctrl_cost(weight: float) -> Term:
    """−``weight`` × Σ u² of the motor commands."""
    return lambda t: -weight * jnp.sum(jnp.square(t.ctrl))


def healthy_ranges(z: tuple[float, float], angle: tuple[float, float],
                   state: tuple[float, float] | None = None) -> Callable[[jax.Array, jax.Array], jax.Array]:
    """Healthy: root height qpos[1] and pitch qpos[2] inside the open intervals ``z``, ``angle`` and,
    where ``state`` is given, every element of (qpos, qvel)[2:] inside it."""

    def healthy(qpos, qvel):
        ok = (z[0] < qpos[1]) & (qpos[1] < z[1]) & (angle[0] < qpos[2]) & (qpos[2] < angle[1])
        if state is not None:
            rest = jnp.concatenate([qpos, qvel])[2:]
            ok = ok & jnp.all((state[0] < rest) & (rest < state[1]))
        return ok

    return healthy


@dataclasses.dataclass(frozen=True)
class Robot:
    """A MuJoCo task's definition (see the module docstring)."""

    xml: str  # MJCF file of gymnasium/envs/mujoco/assets
    frame_skip: int  # physics steps per control step
    joints: tuple[str, ...]  # the joints DCOB drives (each has one motor)
    kp: float  # default PD gains [N·m/rad], [N·m·s/rad] (decided by results/gym_pd)
    kd: float
    terms: dict[str, Term]  # named reward terms, summed into the reward of a control step
    healthy: Callable[[jax.Array, jax.Array], jax.Array] | None  # None: never terminates
    reset_noise: float  # qpos += U(−s, s); qvel += U(−s, s) or s·N(0, 1)
    qvel_noise: str  # "uniform" or "normal"
    vel_clip: float | None  # the observation clips velocities to ±vel_clip (None: not clipped)
    source: str  # the environment it reproduces


_HOPPER_HEALTHY = healthy_ranges(z=(0.7, float("inf")), angle=(-0.2, 0.2), state=(-100.0, 100.0))
_WALKER_HEALTHY = healthy_ranges(z=(0.8, 2.0), angle=(-1.0, 1.0))

ROBOTS: dict[str, Robot] = {
    "hopper": Robot(
        xml="hopper.xml", frame_skip=4, joints=("thigh_joint", "leg_joint", "foot_joint"), kp=400.0, kd=20.0,
        terms={"reward_forward": forward_reward(1.0), "reward_survive": healthy_reward(1.0, _HOPPER_HEALTHY),
               "reward_ctrl": ctrl_cost(1e-3)},
        healthy=_HOPPER_HEALTHY, reset_noise=5e-3, qvel_noise="uniform", vel_clip=10.0, source="Hopper-v5"),
    "walker2d": Robot(
        xml="walker2d_v5.xml", frame_skip=4,
        joints=("thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint", "foot_left_joint"),
        kp=200.0, kd=10.0,
        terms={"reward_forward": forward_reward(1.0), "reward_survive": healthy_reward(1.0, _WALKER_HEALTHY),
               "reward_ctrl": ctrl_cost(1e-3)},
        healthy=_WALKER_HEALTHY, reset_noise=5e-3, qvel_noise="uniform", vel_clip=10.0, source="Walker2d-v5"),
    "halfcheetah": Robot(
        xml="half_cheetah.xml", frame_skip=5, joints=("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"),
        kp=60.0, kd=3.0,
        terms={"reward_forward": forward_reward(1.0), "reward_ctrl": ctrl_cost(0.1)},
        healthy=None, reset_noise=0.1, qvel_noise="normal", vel_clip=None, source="HalfCheetah-v5"),
}


def gymnasium_asset(xml: str) -> Path:
    """The path of MJCF ``xml`` in the installed gymnasium package (not imported: a lookup only)."""
    spec = importlib.util.find_spec("gymnasium")
    if spec is None or spec.origin is None:
        raise ImportError(f"the MuJoCo tasks load their models from gymnasium, which is not installed: "
                          f"pip install 'wfjax[{EXTRA}]'")
    path = Path(spec.origin).parent / "envs" / "mujoco" / "assets" / xml
    if not path.is_file():
        raise ImportError(f"the installed gymnasium has no {xml} (gymnasium>=1.0 needed: pip install 'wfjax[{EXTRA}]')")
    return path


def initial_data(m: mujoco.MjModel) -> mujoco.MjData:
    """The noise-free start: the model's reference positions, zero velocities, forward done
    (Gymnasium's reset before its noise is added)."""
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    return d


@chex.dataclass
class MujocoTaskState:
    """One learner's episode (all leaves float32/int32/bool)."""

    phys: Any  # the engine's physical state (mjx.Data or humanoid_physics.MjPhys)
    steps: jax.Array  # () int32, control steps since reset
    done: jax.Array  # () bool, sticky
    terminal: jax.Array  # () bool, the episode ended unhealthy
    outcome: jax.Array  # () int32, OUTCOME_* code
    invalid: jax.Array  # () bool, the simulation produced NaN/inf (episode ended, state frozen)
    terms: dict  # term name -> () float32, that reward term's sum over the episode so far


def _joint_list(joints) -> tuple[str, ...]:
    if isinstance(joints, str):
        joints = [j.strip() for j in joints.split(",") if j.strip()]
    return tuple(joints)


class MujocoTask:
    """A :class:`Robot` as a :class:`wfjax.envs.base.Env`.

    Args:
      robot: a key of :data:`ROBOTS` (hopper, walker2d, halfcheetah).
      joints: the joints DCOB drives (names, or one comma-separated string; None: the robot's).
      kp, kd: PD gains [N·m/rad], [N·m·s/rad] (None: the robot's).
      clip: the PD command is clipped to this fraction of each motor's ctrlrange (0 < clip ≤ 1).
      max_steps: control steps per episode (Gymnasium's limit: 1000).
      terms: named reward terms replacing the robot's (Python only; functions of a :class:`Transition`).
      physics, physics_threads: the engine, as for the humanoid (:mod:`wfjax.envs.humanoid_physics`).
    The object is hashable by identity and holds the engine; close over it (do not pass it to jit).
    """

    capabilities: ClassVar[Capabilities] = Capabilities(renders_video=True, physics_engine=True, joint_box=True)
    Options: ClassVar[type] = MujocoTaskOptions  # its task.env options (wfjax.envs.options)

    def __init__(self, robot: str = "hopper", joints=None, kp: float | None = None, kd: float | None = None,
                 clip: float = 1.0, max_steps: int = 1000, terms: dict[str, Term] | None = None,
                 physics: str = "auto", physics_threads: int = 0):
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(ROBOTS)}, got {robot!r}")
        spec = ROBOTS[robot]
        self.robot, self.spec, self.name, self.task = robot, spec, robot, robot
        kp = spec.kp if kp is None else kp
        kd = spec.kd if kd is None else kd
        for k, v, ok in (("kp", kp, kp >= 0), ("kd", kd, kd >= 0), ("clip", clip, 0 < clip <= 1)):
            if not (np.isfinite(v) and ok):
                raise ValueError(f"{k} must be finite and {'in (0, 1]' if k == 'clip' else '>= 0'}, got {v}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or not 1 <= max_steps <= MAX_STEPS:
            raise ValueError(f"max_steps must be an integer 1 to {MAX_STEPS}, got {max_steps!r}")
        self.kp, self.kd, self.clip, self.max_steps = float(kp), float(kd), float(clip), int(max_steps)
        self.terms = dict(spec.terms if terms is None else terms)
        if not self.terms or not all(isinstance(k, str) and callable(f) for k, f in self.terms.items()):
            raise ValueError("terms must be a non-empty dict of name -> function of a Transition")
        self.reward_terms = tuple(self.terms)  # the reward's named terms; their episode sums in state.terms

        self.xml_path = gymnasium_asset(spec.xml)
        m = self.mj_model = mujoco.MjModel.from_xml_path(str(self.xml_path))
        self.joints = _joint_list(spec.joints if joints is None else joints)
        self._drive(m)
        self.n_sub = spec.frame_skip
        self.dt = float(m.opt.timestep)
        self.control_dt = self.dt * self.n_sub
        self.nq, self.nv, self.nu = m.nq, m.nv, m.nu
        self.obs_dim = m.nq - 1 + m.nv
        self.q_dim = len(self.joints)
        cp = np.zeros((self.q_dim, self.obs_dim), np.float32)
        cp[np.arange(self.q_dim), self._qadr - 1] = 1.0
        self._cp = jax.device_put(cp)
        self._cp_idx = tuple(int(a) - 1 for a in self._qadr)
        self._cd_idx = tuple(m.nq - 1 + int(a) for a in self._dadr)

        self._data0 = initial_data(m)
        self._check_terms()
        self.engine = hp.model_physics(physics, m, self.n_sub, self._data0, physics_threads)
        self.physics = self.engine.name
        self._qpos0 = jax.device_put(self._data0.qpos.astype(np.float32))
        self._qvel0 = jax.device_put(self._data0.qvel.astype(np.float32))

    def _drive(self, m: mujoco.MjModel) -> None:
        """Addresses of the driven joints and their motors (one-line errors for names the model lacks)."""
        names = [m.joint(j).name for j in range(m.njnt)]
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ValueError(f"joints must name distinct joints of {self.spec.xml}, got {list(self.joints)}")
        motor_of = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)
                    if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
        qadr, dadr, act = [], [], []
        for j in self.joints:
            if j not in names:
                raise ValueError(f"joint {j!r} is not in {self.spec.xml}; its joints: {', '.join(names)}")
            jid = m.joint(j).id
            if jid not in motor_of:
                driven = [names[i] for i in motor_of]
                raise ValueError(f"joint {j!r} of {self.spec.xml} has no motor; joints with one: {', '.join(driven)}")
            qadr.append(m.jnt_qposadr[jid])
            dadr.append(m.jnt_dofadr[jid])
            act.append(motor_of[jid])
        self._qadr, self._dadr, self._act = (np.asarray(a, np.int32) for a in (qadr, dadr, act))
        self._gear = jax.device_put(m.actuator_gear[self._act, 0].astype(np.float32))
        lo, hi = m.actuator_ctrlrange[self._act].T.astype(np.float32)
        limited = m.actuator_ctrllimited[self._act].astype(bool)
        self._ulo = jax.device_put(np.where(limited, self.clip * lo, -np.inf).astype(np.float32))
        self._uhi = jax.device_put(np.where(limited, self.clip * hi, np.inf).astype(np.float32))

    def _check_terms(self) -> None:
        """Every reward term gives a finite scalar at the start (one-line error naming the term)."""
        q = self._data0.qpos.astype(np.float32)
        t = Transition(q, q, self._data0.qvel.astype(np.float32), np.zeros(self.mj_model.nu, np.float32),
                       self.control_dt)
        for name, f in self.terms.items():
            try:
                v = np.asarray(f(t))
            except Exception as e:  # noqa: BLE001 — any failure of a user's term: one line naming it
                raise ValueError(f"reward term {name!r} fails on the initial state: {' '.join(str(e).split())}") from None
            if v.shape != () or not np.isfinite(v):
                raise ValueError(f"reward term {name!r} must give a finite scalar; at the initial state it gives {v!r}")

    def joint_box(self) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        """(low, high, dims): the driven joints' ranges and their dimensions in x (basis functions)."""
        m = self.mj_model
        jid = [m.joint(j).id for j in self.joints]
        lo, hi = m.jnt_range[jid].T
        free = ~m.jnt_limited[jid].astype(bool)
        return np.where(free, -np.pi, lo), np.where(free, np.pi, hi), self._cp_idx

    # ------------------------------------------------------------------ interface
    def share_cores(self, blocks: int) -> None:
        self.engine.share_cores(blocks)

    @property
    def cpu_microbatch(self) -> int:
        return self.engine.cpu_microbatch

    @property
    def cp_matrix(self) -> jax.Array:
        """Ĉ_p (q_dim, obs_dim): the driven joints' angles in x."""
        return self._cp

    def cp(self, x: jax.Array) -> jax.Array:
        """C_p(x): the driven joints' angles."""
        return x[..., self._cp_idx]

    def cd(self, x: jax.Array) -> jax.Array:
        """C_d(x): the driven joints' rates (as observed: clipped where the robot clips)."""
        return x[..., self._cd_idx]

    def start_action(self, state: MujocoTaskState) -> MujocoTaskState:
        return state

    def reset_qpos_qvel(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The noisy start (float32): qpos0 + U(−s, s), 0 + U(−s, s) or s·N(0, 1)."""
        s = self.spec.reset_noise
        kq, kv = jax.random.split(key)
        qpos = self._qpos0 + jax.random.uniform(kq, (self.nq,), jnp.float32, -s, s)
        if self.spec.qvel_noise == "normal":
            qvel = self._qvel0 + s * jax.random.normal(kv, (self.nv,), jnp.float32)
        else:
            qvel = self._qvel0 + jax.random.uniform(kv, (self.nv,), jnp.float32, -s, s)
        return qpos, qvel

    def reset(self, key: jax.Array) -> MujocoTaskState:
        return self.start_at(*self.reset_qpos_qvel(key))

    def start_at(self, qpos, qvel) -> MujocoTaskState:
        """An episode's start at positions / velocities ``qpos``, ``qvel`` (traceable)."""
        f = jnp.array(False)
        return MujocoTaskState(phys=self.engine.start_at(qpos, qvel), steps=jnp.zeros((), jnp.int32), done=f,
                               terminal=f, outcome=jnp.array(OUTCOME_RUNNING, jnp.int32), invalid=f,
                               terms={n: jnp.zeros((), jnp.float32) for n in self.reward_terms})

    def qpos(self, state: MujocoTaskState) -> jax.Array:
        return self.engine.qpos(state.phys)

    def qvel(self, state: MujocoTaskState) -> jax.Array:
        return self.engine.qvel(state.phys)

    def observe(self, state: MujocoTaskState) -> jax.Array:
        """x: positions without the root x, then velocities (clipped to ±vel_clip where the robot clips)."""
        qvel = self.qvel(state)
        if self.spec.vel_clip is not None:
            qvel = jnp.clip(qvel, -self.spec.vel_clip, self.spec.vel_clip)
        x = jnp.concatenate([self.qpos(state)[1:], qvel])
        return jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)

    def pd_ctrl(self, state: MujocoTaskState, command: jax.Array, kp=None, kd=None) -> jax.Array:
        """The motor commands u (nu,) of the PD law (module docstring) for desired angles ``command``;
        ``kp``, ``kd``: other gains than the task's (may be traced: gain studies)."""
        kp = self.kp if kp is None else kp
        kd = self.kd if kd is None else kd
        q = self.qpos(state)[self._qadr]
        dq = self.qvel(state)[self._dadr]
        u = jnp.clip((kp * (command - q) - kd * dq) / self._gear, self._ulo, self._uhi)
        return jnp.zeros(self.nu, jnp.float32).at[self._act].set(u)

    def step(self, state: MujocoTaskState, command: jax.Array):
        """Advance one control step towards desired angles ``command``: (state, reward, done, obs)."""
        command = self._check_command(command)
        state, terms, done, obs = self.step_ctrl(state, self.pd_ctrl(state, command))
        return state, sum(terms.values()).astype(jnp.float32), done, obs

    def step_ctrl(self, state: MujocoTaskState, ctrl: jax.Array):
        """Advance one control step with motor commands ``ctrl`` (nu,) held over it:
        (state, {term: value}, done, obs). A non-finite state or term ends the episode as invalid
        (the state frozen, every term 0)."""
        ctrl = jnp.asarray(ctrl, jnp.float32)
        phys, _, ok = self.engine.advance(state.phys, ctrl)
        qpos, qvel = self.engine.qpos(phys), self.engine.qvel(phys)
        t = Transition(self.qpos(state), qpos, qvel, ctrl, self.control_dt)
        terms = {k: jnp.asarray(f(t), jnp.float32) for k, f in self.terms.items()}
        fail = jnp.array(False) if self.spec.healthy is None else ~self.spec.healthy(qpos, qvel)
        steps = state.steps + 1
        timeout = steps >= self.max_steps
        ends_now = ~state.done & (fail | timeout)
        outcome = jnp.where(ends_now, jnp.where(fail, OUTCOME_FAILURE, OUTCOME_TIMEOUT), state.outcome)
        new = MujocoTaskState(phys=phys, steps=steps, done=state.done | fail | timeout,
                              terminal=state.terminal | (ends_now & fail), outcome=outcome.astype(jnp.int32),
                              invalid=jnp.array(False), terms={n: state.terms[n] + terms[n] for n in self.reward_terms})
        finite = ok & jnp.all(jnp.stack([jnp.isfinite(terms[n]) for n in self.reward_terms]))
        bad = state.invalid | ~finite
        frozen = state.replace(steps=steps, done=jnp.array(True),
                               terminal=jnp.where(state.invalid, state.terminal, False),
                               outcome=jnp.array(OUTCOME_INVALID, jnp.int32), invalid=jnp.array(True))
        new = jax.tree.map(lambda x, y: jnp.where(bad, x, y), frozen, new)
        terms = {k: jnp.where(bad, 0.0, v) for k, v in terms.items()}
        return new, terms, new.done, self.observe(new)

    def _check_command(self, command) -> jax.Array:
        shape, dtype = getattr(command, "shape", None), getattr(command, "dtype", None)
        if shape != (self.q_dim,) or dtype is None or not jnp.issubdtype(dtype, jnp.floating):
            raise ValueError(f"{self.name}.step: command must have shape ({self.q_dim},) and a float dtype "
                             f"(desired angles of {', '.join(self.joints)}); got shape {shape} dtype {dtype}")
        return jnp.asarray(command, jnp.float32)

    def __repr__(self) -> str:
        return (f"MujocoTask(robot={self.robot!r}, joints={list(self.joints)}, kp={self.kp}, kd={self.kd}, "
                f"clip={self.clip}, physics={self.physics!r})")
