"""Model helpers of the humanoid01 environment (MJCF loading, PD drive, contact LPF, observation).

Robot facts: ``docs/humanoid.md`` (the authors' reference implementation, SkyAI, in our words). Paper: §VI, eqs. 25–29.

Everything here is a pure function of explicit arguments (no module-level mutable state): the
environment class in :mod:`wfjax.envs.humanoid` composes them.
"""

from __future__ import annotations

import math
from importlib import resources

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from wfjax.envs.options import CONTROL_DT, PhysicsConfig  # noqa: F401 (defined there, light; re-exported)

N_LINKS = 18  # L0..L17 (docs/humanoid.md#links); body id = link index + 1 (body 0 is the world)
N_JOINTS = 17  # J0..J16 (docs/humanoid.md#joints); actuator k drives joint Jk
Q_DIM = 5
OBS_DIM = 21
INIT_Z = 0.242095  # docs/humanoid.md#initial-state: torso COM height at start
START_SINK = 1e-7  # [m] the start is this much below the touching height (standing_data)

# 5-D command -> 17 joint targets (docs/humanoid.md#drive coupling): (u0..u4) -> (J1,J4), (J3,J6), (J8,J13),
# (J9,J14), (J10,J15); all other joints are PD-held at 0.
COUPLING = ((1, 4), (3, 6), (8, 13), (9, 14), (10, 15))
LEFT_JOINTS = (1, 3, 8, 9, 10)  # the observed copies (docs/humanoid.md#state, state idx 5..9 and 16..20)
JOINT_DIMS = (5, 6, 7, 8, 9)  # the state indices of their angles: C_p(x) = x[JOINT_DIMS] (eq. 27)
# Joint-angle box of C_p = (J1, J3, J8, J9, J10) in radians (docs/humanoid.md#joints limits): where basis-function
# centres (wfjax.cli.make_basis) and random motions (the benchmarks' raw-env workload) are placed.
JOINT_LOW = (-np.pi / 2, -np.pi / 2, -np.pi / 2, -0.78 * np.pi, -np.pi)
JOINT_HIGH = (0.99 * np.pi, np.pi / 2, np.pi / 2, np.pi / 18, np.pi)

TORSO, HEAD = 0, 1
# Jump task "other link" group (docs/humanoid.md#jump): arms, hip spheres, thighs, shanks, ankle spheres.
JUMP_LIMB_LINKS = (2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 14, 15, 16)

GAINS = {
    # name: (Kp [N·m/rad], Kd [N·m·s/rad], |torque| max [N·m])
    "paper": (5.0, 1.6, 2.06),  # paper §VI (eq. 29 and u_max)
    "reference": (2.5, 0.08, 1.029),  # SkyAI defaults (docs/humanoid.md#constants)
}

LPF_F = 10.0  # Hz (docs/humanoid.md#contact-filter)
LPF_Q = 0.8
LPF_THRESHOLD = 0.1


def coupling_matrix() -> np.ndarray:
    """The constant 17×5 0/1 matrix mapping the command u to the 17 joint targets (docs/humanoid.md#drive)."""
    a = np.zeros((N_JOINTS, Q_DIM), np.float32)
    for k, joints in enumerate(COUPLING):
        for j in joints:
            a[j, k] = 1.0
    return a


def cp_selection_matrix() -> np.ndarray:
    """The (5, 21) matrix Ĉ_p with C_p(x) = Ĉ_p x (eq. 27; paper footnote 1)."""
    c = np.zeros((Q_DIM, OBS_DIM), np.float32)
    c[np.arange(Q_DIM), JOINT_DIMS] = 1.0
    return c


def asset_path() -> str:
    return str(resources.files("wfjax") / "assets" / "humanoid01.xml")


def load_mj_model(cfg: PhysicsConfig, floor_sensors: bool = False) -> mujoco.MjModel:
    """C MuJoCo model of humanoid01 with the options of ``cfg`` (docs/humanoid.md, #mujoco-model).

    ``floor_sensors`` adds one contact sensor per link (sensordata[k]: number of contacts of link k's
    geom with the floor, dist ≤ margin = 0), for the C MuJoCo engine. Sensors do not act on the
    dynamics; ``mj_step`` evaluates them at the state before the step, as MJX's contact list."""
    if cfg.gains not in GAINS:
        raise ValueError(f"gains must be one of {sorted(GAINS)}, got {cfg.gains!r}")
    spec = mujoco.MjSpec.from_file(asset_path())
    if not cfg.self_collision or cfg.collide_all:
        for p in list(spec.pairs):
            spec.delete(p)
    _contact_options(spec, cfg)
    if floor_sensors:
        _add_floor_sensors(spec)
    m = spec.compile()
    kp, kd, umax = GAINS[cfg.gains]
    m.opt.timestep = cfg.dt
    m.opt.iterations = cfg.iterations
    m.opt.ls_iterations = cfg.ls_iterations
    # PD law eq. 29 as a MuJoCo position actuator: force = kp (q* - q) - kv q̇, clipped to ±umax
    # (the clip applies to the sum, as in the reference, docs/humanoid.md#drive).
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, :3] = np.array([0.0, -kp, -kd])
    m.actuator_forcerange[:] = np.array([-umax, umax])
    m.dof_armature[6:] = cfg.armature
    m.opt.noslip_iterations = cfg.noslip_iterations
    cones = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
    if cfg.cone not in cones:
        raise ValueError(f"cone must be one of {sorted(cones)}, got {cfg.cone!r}")
    m.opt.cone = cones[cfg.cone]
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def _contact_options(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    """friction / contact_timeconst / contact_dampratio on every geom and explicit pair (a pair does
    not inherit its geoms' values); collide_all: link geoms collide with each other (MuJoCo's
    parent-child filter then excludes exactly the jointed pairs, as ODE's, docs/humanoid.md#contacts)."""
    if cfg.friction is not None and cfg.friction <= 0:
        raise ValueError(f"friction must be > 0, got {cfg.friction}")
    if cfg.contact_timeconst is not None and not cfg.contact_timeconst >= 2 * cfg.dt:  # MuJoCo's refsafe
        raise ValueError(f"contact_timeconst must be >= 2 × physics_dt = {2 * cfg.dt:g} s (MuJoCo uses "
                         f"{2 * cfg.dt:g} s for any smaller one), got {cfg.contact_timeconst}")
    if cfg.contact_dampratio is not None and cfg.contact_dampratio <= 0:
        raise ValueError(f"contact_dampratio must be > 0, got {cfg.contact_dampratio}")
    if cfg.noslip_iterations < 0:
        raise ValueError(f"noslip_iterations must be >= 0, got {cfg.noslip_iterations}")
    for name in ("iterations", "ls_iterations"):  # 0 or fewer: the solver never moves the constraints
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    if cfg.armature < 0:  # a negative rotor inertia makes the mass matrix singular
        raise ValueError(f"armature must be >= 0 [kg·m²], got {cfg.armature}")
    for el in list(spec.geoms) + list(spec.pairs):
        if cfg.friction is not None:
            el.friction[0] = cfg.friction
        if cfg.contact_timeconst is not None:
            el.solref[0] = cfg.contact_timeconst
        if cfg.contact_dampratio is not None:
            el.solref[1] = cfg.contact_dampratio
    if cfg.collide_all:
        for g in spec.geoms:
            if g.name != "floor":
                g.conaffinity = 1


def _add_floor_sensors(spec: mujoco.MjSpec) -> None:
    """Sensor k: contacts ("found") of link k's only geom with the floor (see load_mj_model)."""
    bodies = [spec.body(f"L{k}") for k in range(N_LINKS)]
    if any(b is None or len(b.geoms) != 1 for b in bodies):
        raise ValueError("humanoid01: every link L0..L17 must have exactly one geom")
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    for b in bodies:
        s = spec.add_sensor()
        s.type = mujoco.mjtSensor.mjSENS_CONTACT
        s.objtype, s.objname = mujoco.mjtObj.mjOBJ_GEOM, b.geoms[0].name
        s.reftype, s.refname = mujoco.mjtObj.mjOBJ_GEOM, "floor"
        s.intprm = [found, 0, 1]  # data = found, reduce = none, num = 1


def standing_data(m: mujoco.MjModel) -> mujoco.MjData:
    """The start of every episode (docs/humanoid.md#initial-state): standing, joints 0, forward kinematics done.

    The MJCF places the feet exactly at the floor (distance 0), a borderline contact that float64
    C MuJoCo reports as +2e-17 m (no contact) and float32 MJX as touching. The robot is lowered by
    START_SINK so that both engines see the feet on the floor at the first step, as the warm-started
    contact filter assumes (docs/humanoid.md#contact-filter); 0.1 µm changes nothing else measurably."""
    d = mujoco.MjData(m)
    d.qpos[2] -= START_SINK
    mujoco.mj_forward(m, d)
    return d


def lpf_coeff(h: float) -> float:
    """Filter gain a = 1 − exp(−2π f h) of the contact low-pass filter (docs/humanoid.md#contact-filter)."""
    return 1.0 - math.exp(-2.0 * math.pi * LPF_F * h)


def lpf_update(s1: jax.Array, s2: jax.Array, x: jax.Array, a: float) -> tuple[jax.Array, jax.Array]:
    """One step of the second-order LPF of docs/humanoid.md#contact-filter: e = x − s2 − s1/q; s1 += a e; s2 += a s1."""
    e = x - s2 - s1 / LPF_Q
    s1 = s1 + a * e
    s2 = s2 + a * s1
    return s1, s2


def lpf_warm_unit(h: float) -> tuple[float, float]:
    """(s1, s2) after 2/(f h) steps from zero with input 1 (the warm start of docs/humanoid.md#contact-filter).

    The filter is linear, so warming with a raw vector x gives (x·s1_unit, x·s2_unit).
    """
    n = int(round(2.0 / (LPF_F * h)))
    a = lpf_coeff(h)
    s1 = s2 = 0.0
    for _ in range(n):
        e = 1.0 - s2 - s1 / LPF_Q
        s1 += a * e
        s2 += a * s1
    return s1, s2


def floor_contact_map(m: mujoco.MjModel) -> np.ndarray:
    """Per geom: the link index whose geom it is (−1 for the floor / non-link geoms)."""
    out = np.full(m.ngeom, -1, np.int32)
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if b >= 1:
            out[g] = b - 1
    return out


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotate v by the unit quaternion q = (w, x, y, z)."""
    w, u = q[0], q[1:]
    return v + 2.0 * jnp.cross(u, jnp.cross(u, v) + w * v)


def wrap_angle(a: jax.Array) -> jax.Array:
    """Wrap to [−π, π) (ODE reports wrapped hinge angles, docs/humanoid.md#sign-convention)."""
    return (a + jnp.pi) % (2.0 * jnp.pi) - jnp.pi


def observe_state(qpos: jax.Array, qvel: jax.Array, qpos_adr, dof_adr) -> jax.Array:
    """21-D state x of eq. 25 / docs/humanoid.md#state from the positions and velocities (float32).

    qpos[0:3] torso COM (body frame origin = COM), qpos[3:7] quaternion (w,x,y,z), qvel[0:3] world
    linear velocity, qvel[3:6] body-frame angular velocity (rotated to the world frame here).
    """
    quat = qpos[3:7]
    w_world = quat_rotate(quat, qvel[3:6])
    return jnp.concatenate(
        [
            qpos[2:3],
            quat,
            wrap_angle(qpos[qpos_adr]),
            qvel[0:3],
            w_world,
            qvel[dof_adr],
        ]
    ).astype(jnp.float32)
