"""The three action spaces compared by the paper: DCOB (§III-B), WF-DCOB (§III-C, D) and plain
wire-fitting (§V-B, §VI-B).

Each action set exposes the same pure functions, so the learner and the training loop do not care
which one they drive:

* ``init_params(key)``            -> parameter pytree θ
* ``choice_values(θ, φ)``         -> q_i(x) for every choice i (DCOB action or wire); V(x) = max
* ``value_factors(θ, q, i, u)``   -> Q(x, u) from the choice values q = q_i(x), and ∇_θ Q in factored
  form (∂Q/∂q_i, the gradient of the other parameters): ∇ of the value weights is (∂Q/∂q) ⊗ φ(x)
* ``grad_tree(dq, φ, rest)``       -> the factored gradient as a pytree like θ
* ``control(θ, i)``               -> the action vector u of choice i (DCOB: (g_ℓ, C_p(μ_k)))
* ``project(θ)``                  -> θ with the constraints applied (after every update)
* ``begin(θ, i, q_now, φ)``       -> :class:`Execution` of the chosen action from the current state
* ``command(exe, q_now)``         -> desired position q^d for the next control step

``method=nac`` (:class:`NAC`) adds a continuous refinement of each choice: ``refines`` is True and
``refine(θ, i, φ, key, σ)`` / ``execute(u, i, q_now, φ)`` replace ``control`` / ``begin`` at a choice
(:func:`wfjax.train.semimdp.choose`); the other action sets have ``refines = False``.

Execution (``Execution``): trajectory methods follow the cubic of eqs. (9)-(10), abbreviated, with
q^d(t_n + t_a + δt) commanded at each control step; plain wire-fitting commands q^d = C_p(x(t)) + u
for T_WF seconds (eqs. 33-34; on the maze Ctrl = q^d − C_p(x) so the control input is u itself).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import chex
import jax
import jax.numpy as jnp
import numpy as np

from . import nac, trajectory, wirefit
from .ngnet import NGnet, features, nearest_distances
from .schema import DCOBConfig, NACConfig, TrajectoryConfig, WFConfig, WFDCOBConfig


@chex.dataclass
class Execution:
    """A running action: cubic trajectory data (q0, qf, dqf, T), offset for direct control, the
    number of control steps ``n`` and the step counter ``j``."""

    q0: jax.Array
    qf: jax.Array
    dqf: jax.Array
    T: jax.Array
    offset: jax.Array
    n: jax.Array
    j: jax.Array


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class ActionSetBase:
    """Shared geometry: the NGnet, the env's C_p / C_d matrices and the control step, and the
    trajectory options of :class:`wfjax.core.schema.TrajectoryConfig` (no defaults here: an action set
    is built from its config section by ``from_config``).

    Derived constants are cached as numpy arrays (never tracers), so they fold into the compiled loop.
    """

    refines: ClassVar[bool] = False  # a choice draws a continuous refinement (NAC)

    net: NGnet
    cp_matrix: np.ndarray  # (Q, D)
    cd_matrix: np.ndarray  # (Q, D)
    dt: float
    max_action_steps: int
    norm: str
    dn_floor: str
    abbreviate: bool
    # the reference's trajectory generator commands q^d(t_n + j δt), j = 0, 1, ...: the first command
    # of every action is the current position (docs/algorithms.md#command-timing); False: q^d(t_n + (j+1) δt)
    hold_first: bool

    @classmethod
    def from_config(cls, cfg, **geometry):
        """The action set of a method section (``cfg``: its wfjax.core.schema config; ``geometry``: net,
        cp_matrix, cd_matrix, dt, max_action_steps); the learner's grad_clip / trace_max stay out."""
        opts = {k: getattr(cfg, k) for k in cfg.keys() if k not in ("grad_clip", "trace_max")}
        return cls(**geometry, **opts)

    # -- derived constants -------------------------------------------------------------------
    @property
    def q_dim(self) -> int:
        return int(self.cp_matrix.shape[0])

    @functools.cached_property
    def centres_q(self) -> jax.Array:
        """C_p(μ_k) for every BF (K, Q)."""
        return (np.asarray(self.net.mu, np.float64) @ self.cp_matrix.T).astype(np.float32)

    @functools.cached_property
    def centres_dq(self) -> jax.Array:
        """C_d(μ_k) for every BF (K, Q)."""
        return (np.asarray(self.net.mu, np.float64) @ self.cd_matrix.T).astype(np.float32)

    @functools.cached_property
    def dn(self) -> jax.Array:
        """d_n^Q(k) of eq. (15) for every BF (K,)."""
        return nearest_distances(self.net, self.cp_matrix, self.norm, self.dn_floor).astype(np.float32)

    def features(self, x):
        return features(self.net, x)

    # -- execution ---------------------------------------------------------------------------
    def _trajectory(self, q_now, qf, dqf, T, phi, d=None) -> Execution:
        """Generating + abbreviating steps of §III-B for a cubic from q_now to (qf, dqf, 0); ``d``: the
        abbreviation distance (default ||qf − q_now||)."""
        if self.abbreviate:
            if d is None:
                d = trajectory.distance(qf, q_now, self.norm)
            T_n = trajectory.abbreviated(T, trajectory.feature_weighted_dn(phi, jnp.asarray(self.dn)), d)
        else:
            T_n = T
        n = trajectory.num_steps(T_n, self.dt, self.max_action_steps)
        z = jnp.zeros_like(q_now)
        return Execution(q0=q_now, qf=qf, dqf=dqf, T=T, offset=z, n=n, j=jnp.int32(0))

    def command(self, exe: Execution, q_now):
        """Following step: q^d(t_n + (j+1)δt) on the cubic (eq. 9), clamped at T_f."""
        t = (exe.j + (0 if self.hold_first else 1)).astype(jnp.float32) * self.dt
        return trajectory.cubic(exe.q0, exe.qf, exe.dqf, jnp.zeros_like(exe.qf), exe.T, t)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class DCOB(ActionSetBase):
    """Discrete DCOB (§III-B): actions a = (k, g_ℓ), index a = k·|I| + ℓ, linear Q(x,a) = θ_a·φ(x)."""

    intervals: tuple[float, ...]
    # abbreviation distance d: "joints" ||C_p(μ_k) − C_p(x)|| (paper, reference DCOB-Q) or "state"
    # ||μ_k − x|| over the whole state (the reference's crawl DCOB, MDCOB1 with SetTargetByState:
    # docs/humanoid.md#learning-parameters; needs x in ``begin``)
    abbreviate_distance: str

    @property
    def n_choices(self) -> int:
        return self.net.size * len(self.intervals)

    def init_params(self, key):
        return jnp.zeros((self.n_choices, self.net.size), jnp.float32)

    def choice_values(self, theta, phi):
        return theta @ phi

    def control(self, theta, i):
        k, l = i // len(self.intervals), i % len(self.intervals)
        g = jnp.asarray(self.intervals, jnp.float32)[l]
        return jnp.concatenate([g[None], jnp.asarray(self.centres_q)[k]])

    def value_factors(self, theta, q, i, u):
        """Q(x,a) = θ_a·φ(x) = q_a; ∇_θ Q is φ(x) in row a (= i): ∂Q/∂q is one-hot."""
        return q[i], jax.nn.one_hot(i, q.shape[0], dtype=q.dtype), None

    def grad_tree(self, dq, phi, rest):
        return dq[:, None] * phi[None, :]

    def project(self, theta):
        return theta

    def begin(self, theta, i, q_now, phi, x=None) -> Execution:
        k, l = i // len(self.intervals), i % len(self.intervals)
        g = jnp.asarray(self.intervals, jnp.float32)[l]
        qf = jnp.asarray(self.centres_q)[k]
        T = trajectory.interval(g, qf, q_now)  # eq. (12)
        d = None
        if self.abbreviate_distance == "state":
            if x is None:
                raise ValueError("DCOB(abbreviate_distance='state').begin needs the state x")
            d = trajectory.distance(jnp.asarray(self.net.mu, jnp.float32)[k], x, self.norm)
        return self._trajectory(q_now, qf, jnp.asarray(self.centres_dq)[k], T, phi, d)


class _WireFittingValues:
    """Values, controls and gradients of a wire-fitting action set (eqs. 2-8); needs C and eps."""

    def choice_values(self, params, phi):
        return wirefit.wire_values(params, phi)

    def control(self, params, i):
        return params.U[i]

    def value_factors(self, params, q, i, u):
        return wirefit.value_and_factors(q, params.U, u, self.C, self.eps)

    def grad_tree(self, dq, phi, g_U):
        return wirefit.Wires(dq[:, None] * phi[None, :], g_U)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class WFDCOB(_WireFittingValues, ActionSetBase):
    """WF-DCOB (§III-C): |K|·|I_R| wires, wire i = k·|I_R| + r tied to BF k and interval range r,
    U_i = (g_i, q_i^trg), executed through the DCOB trajectory with C_p(μ_k) → q_i^trg,
    C_d(μ_k) → 0 and T_f = g_i·δC_p(x_n, μ_k)."""

    interval_ranges: tuple[tuple[float, float], ...]
    Fn: float
    C: float
    eps: float
    interval_unit_from: str  # "centre" (paper: δC_p(x_n, μ_k)) or "target" (reference)
    project_norm: str | None  # norm of the eq. (13) ball: None = ``norm`` (docs/algorithms.md#wf-dcob-constraints)

    @property
    def n_choices(self) -> int:
        return self.net.size * len(self.interval_ranges)

    @functools.cached_property
    def _ranges(self):
        r = np.asarray(self.interval_ranges, np.float32)  # (NI, 2)
        return np.tile(r, (self.net.size, 1))  # (W, 2)

    @functools.cached_property
    def _bf(self):
        return np.repeat(np.arange(self.net.size), len(self.interval_ranges))

    def init_params(self, key):
        """Eq. (16): g_i = (g_s + g_e)/2, q_i^trg = C_p(μ_{k_i}); θ_i = 0."""
        r = jnp.asarray(self._ranges)
        U = jnp.concatenate([r.mean(axis=1, keepdims=True), jnp.asarray(self.centres_q)[self._bf]], axis=1)
        return wirefit.Wires(jnp.zeros((self.n_choices, self.net.size), jnp.float32), U)

    def project(self, params):
        """Constraints of §III-C: eq. (13) (target within F_n·d_n^Q(k_i) of C_p(μ_{k_i})) and
        g_i ∈ [g_i^s, g_i^e].

        The ball of eq. (13) is measured in ``project_norm`` (default: ``norm``, the norm of d_n^Q).
        The reference's MAVFWireFittingDCOB measures it in its own norm setting, L2 unless set; its
        maze agent sets the max-norm there as for d_n^Q (docs/algorithms.md#wf-dcob-constraints).
        ``norm=max, project_norm=l2`` projects onto the disc inscribed in the square."""
        r = jnp.asarray(self._ranges)
        g = jnp.clip(params.U[:, 0], r[:, 0], r[:, 1])
        c = jnp.asarray(self.centres_q)[self._bf]
        radius = self.Fn * jnp.asarray(self.dn)[self._bf]
        diff = params.U[:, 1:] - c
        pnorm = self.project_norm or self.norm
        dist = jnp.max(jnp.abs(diff), -1) if pnorm == "max" else jnp.linalg.norm(diff, axis=-1)
        scale = jnp.where(dist > radius, radius / jnp.maximum(dist, 1e-12), 1.0)
        q = c + diff * scale[:, None]
        return wirefit.Wires(params.theta, jnp.concatenate([g[:, None], q], axis=1))

    def begin(self, params, i, q_now, phi, x=None) -> Execution:
        g, qf = params.U[i, 0], params.U[i, 1:]
        ref = jnp.asarray(self.centres_q)[jnp.asarray(self._bf)[i]] if self.interval_unit_from == "centre" else qf
        T = trajectory.interval(g, ref, q_now)  # eq. (12)
        return self._trajectory(q_now, qf, jnp.zeros_like(qf), T, phi)


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class WireFitting(_WireFittingValues, ActionSetBase):
    """Plain wire-fitting (§V-B, §VI-B): U_i drawn uniformly over the control box [u_low, u_high];
    the selected u is applied for T_WF seconds as q^d = C_p(x(t)) + u (eqs. 33-34).

    With ``normalized`` (default) the wires live in box-normalised units ([-1, 1] per dimension),
    so the distances ||u − U_i||² of eq. (3) do not depend on the units of the control: on the maze
    the raw controls are displacements of at most 0.03, whose squared distances (~1e-3) are close to
    ε and would blend all wires into one value. ``normalized=False`` uses the raw units.
    """

    wires: int
    u_low: tuple[float, ...]
    u_high: tuple[float, ...]
    T_wf: float
    C: float
    eps: float
    normalized: bool

    @classmethod
    def from_config(cls, cfg: WFConfig, **geometry):
        """The control box is [−u_range, u_range] in every joint; plain wire-fitting follows no
        trajectory, so the trajectory options are inert (:class:`TrajectoryConfig`'s)."""
        half = (cfg.u_range,) * int(np.shape(geometry["cp_matrix"])[0])
        inert = {k: getattr(TrajectoryConfig(), k) for k in TrajectoryConfig.keys()}
        return cls(**geometry, **inert, wires=cfg.wires, u_low=tuple(-h for h in half), u_high=half, T_wf=cfg.T_wf,
                   C=cfg.C, eps=cfg.eps, normalized=cfg.normalized)

    @property
    def n_choices(self) -> int:
        return self.wires

    def _box(self):
        lo, hi = jnp.asarray(self.u_low, jnp.float32), jnp.asarray(self.u_high, jnp.float32)
        return (-jnp.ones_like(lo), jnp.ones_like(hi)) if self.normalized else (lo, hi)

    def to_control(self, U):
        """Wire control → control-input units."""
        if not self.normalized:
            return U
        lo, hi = jnp.asarray(self.u_low, jnp.float32), jnp.asarray(self.u_high, jnp.float32)
        return (hi + lo) / 2 + U * (hi - lo) / 2

    def init_params(self, key):
        lo, hi = self._box()
        U = jax.random.uniform(key, (self.wires, lo.shape[0]), minval=lo, maxval=hi)
        return wirefit.Wires(jnp.zeros((self.wires, self.net.size), jnp.float32), U)

    def project(self, params):
        """Keep every U_i inside the control-input box."""
        lo, hi = self._box()
        return wirefit.Wires(params.theta, jnp.clip(params.U, lo, hi))

    def begin(self, params, i, q_now, phi, x=None) -> Execution:
        n = jnp.int32(max(1, round(self.T_wf / self.dt)))
        z = jnp.zeros_like(q_now)
        return Execution(q0=z, qf=z, dqf=z, T=jnp.float32(0.0), offset=self.to_control(params.U[i]), n=n,
                         j=jnp.int32(0))

    def command(self, exe: Execution, q_now):
        return q_now + exe.offset


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class NAC(ActionSetBase):
    """NAC over the DCOB action space (§VIII; :mod:`wfjax.core.nac`, docs/nac.md): the choice
    i = k·|I_R| + r (WF-DCOB's wire index) by DCOB's Boltzmann rule over linear values θ_i·φ(x)
    (Peng's Q(λ), one-hot value factors, no constraints on θ), refined by a Gaussian actor:
    u = (g, q_trg) = S_i(z), z ~ N(W_i φ(x), σ² I), inside eq. (13)'s ball and the range of I_R for
    every W. u runs as WF-DCOB runs a wire: C_p(μ_k) → q_trg, C_d(μ_k) → 0, T_f = g·δC_p(x_n, μ_k).
    The parameters are :class:`wfjax.core.nac.Params` (θ, W); the LSTD statistics and the
    per-learner σ schedule and step size live in the learner's :class:`wfjax.core.nac.Critic`."""

    refines: ClassVar[bool] = True

    interval_ranges: tuple[tuple[float, float], ...]
    Fn: float
    ball_norm: str | None  # None: ``norm``
    sigma0: float
    sigma_decay: float
    sigma_min: float
    actor_step: float
    critic_lam: float
    forget: float
    update_every: int
    actor: str
    ridge: float
    critic: str
    critic_step: float
    advantage_step: float

    @property
    def n_choices(self) -> int:
        return self.net.size * len(self.interval_ranges)

    @property
    def region_norm(self) -> str:
        return self.ball_norm or self.norm

    @functools.cached_property
    def regions(self) -> nac.Regions:
        """The constraint region of every choice, as numpy constants (those of :func:`wfjax.core.nac.regions`:
        centres C_p(μ_k), radii F_n·d_n^Q(k), the ranges of I_R)."""
        bf = np.repeat(np.arange(self.net.size), len(self.interval_ranges))
        r = np.tile(np.asarray(self.interval_ranges, np.float32), (self.net.size, 1))
        return nac.Regions(centre=np.asarray(self.centres_q)[bf], radius=(self.Fn * np.asarray(self.dn)[bf]).astype(np.float32),
                           g_lo=r[:, 0], g_hi=r[:, 1])

    @property
    def action_dim(self) -> int:
        return 1 + self.q_dim

    @property
    def actor_shape(self) -> tuple[int, ...]:
        return (self.n_choices,) * (self.actor == "per_choice") + (self.action_dim, self.net.size)

    def init_params(self, key):
        """θ = 0 (as DCOB) and W = 0: every choice's mean action is eq. (16)'s wire."""
        return nac.Params(theta=jnp.zeros((self.n_choices, self.net.size), jnp.float32),
                          W=nac.init_actor(self.n_choices, self.action_dim, self.net.size, self.actor))

    def init_critic(self, hyper: nac.Hyper | None = None) -> nac.Critic:
        """Empty critic statistics (LSTD over [φ; ψ], side K + |W|; or the incremental critic's v, w) and this
        learner's NAC values (default: the config's)."""
        hyper = nac.Hyper(*(getattr(self, k) for k in nac.HYPER)) if hyper is None else hyper
        return nac.init_critic(self.net.size, int(np.prod(self.actor_shape)), hyper, self.critic)

    def choice_values(self, params, phi):
        return params.theta @ phi

    def value_factors(self, params, q, i, u):
        """Q(x, i) = θ_i·φ(x) (DCOB's linear value of the choice): ∂Q/∂q is one-hot."""
        return q[i], jax.nn.one_hot(i, q.shape[0], dtype=q.dtype), None

    def grad_tree(self, dq, phi, rest):
        return nac.Params(theta=dq[:, None] * phi[None, :], W=jnp.zeros(self.actor_shape, jnp.float32))

    def project(self, params):
        return params  # the squash keeps every action inside the constraints

    def control(self, params, i):
        """The mean action S_i(W_i·0) = eq. (16)'s wire of choice i (a placeholder before the first choice)."""
        reg = self.regions
        return nac.squash(jnp.zeros(self.action_dim, jnp.float32), jnp.asarray(reg.centre)[i],
                          jnp.asarray(reg.radius)[i], jnp.asarray(reg.g_lo)[i], jnp.asarray(reg.g_hi)[i],
                          self.region_norm)

    def refine(self, params, i, phi, key, sigma=None):
        """(:class:`wfjax.core.nac.Sample`, u = S_i(z)) of choice i: z ~ N(W_i φ(x), σ² I), or the mean where ``sigma`` is None."""
        reg = nac.Regions(*(jnp.asarray(a) for a in self.regions))
        return nac.refine(key, params.W, reg, i, phi, sigma, self.region_norm)

    def execute(self, u, i, q_now, phi) -> Execution:
        """u = (g, q_trg) run as a WF-DCOB wire of BF k = i // |I_R|: T_f = g·δC_p(x_n, μ_k) (eq. 12)."""
        k = i // len(self.interval_ranges)
        g, qf = u[0], u[1:]
        T = trajectory.interval(g, jnp.asarray(self.centres_q)[k], q_now)
        return self._trajectory(q_now, qf, jnp.zeros_like(qf), T, phi)

    def begin(self, params, i, q_now, phi, x=None) -> Execution:
        return self.execute(self.control(params, i), i, q_now, phi)


# method name (wfjax.core.schema.METHODS) -> its action set
ACTION_SETS = {DCOBConfig.name: DCOB, WFDCOBConfig.name: WFDCOB, WFConfig.name: WireFitting, NACConfig.name: NAC}
