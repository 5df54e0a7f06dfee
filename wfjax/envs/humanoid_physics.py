"""The humanoid's two physics engines behind one interface (issue 12).

An engine owns the rigid-body simulation and nothing else: the env (:mod:`wfjax.envs.humanoid`) gives
it the 17 PD targets of a control step and gets back the new physical state and, per physics
substep, what the shared task code needs — the raw floor contact of each link (the input of the
10 Hz contact filter), the torso height and the torso's horizontal velocity. Observation, PD
coupling, the filter, rewards, termination and resets are written once, in the env.

* :class:`MjxPhysics` — MuJoCo MJX: pure JAX, traced into the compiled loop (accelerators).
* :class:`MujocoPhysics` — C MuJoCo's threaded batch (``mujoco.batch``): the whole batch of learners
  is advanced by one call per control step (the ``n_sub`` substeps of every learner in one threaded
  call) from inside the same compiled loop (CPUs): an XLA FFI handler around the C batch API
  (:mod:`wfjax.envs.mj_ffi`, built on first use) or, where it cannot be built, a ``jax.pure_callback``
  doing the same through ``mujoco.batch.Batch`` (bit-identical results).

The C engine's state stays in the JAX carry: the float64 ``mjSTATE_INTEGRATION`` row of each learner
(time, qpos, qvel, act, warm-start, ctrl, …, as ``mj_getState`` writes it) held bit-exactly as pairs
of uint32 words (JAX runs in float32). The callback is therefore a pure function (row, targets) →
(next row, substep quantities): checkpoints, resume, per-learner resets, vmap, micro-batches and
sharding need no special case, and results do not depend on the thread count (the Batch is
bit-identical to one MjData per simulation at any ``nthread``). The ``Batch`` objects are scratch
space and a thread pool, cached per calling thread and batch size.

Both engines integrate MuJoCo's ``implicitfast`` step with the PD law as position actuators with
``forcerange``; C MuJoCo drops the damping derivative of clamped actuators itself, MJX gets it from
:func:`mjx_physics_step`.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from wfjax.envs import humanoid_model as hm
from wfjax.envs import usable_cores
from wfjax.envs import mj_ffi

from wfjax.envs.options import PHYSICS  # the engine names (defined there)


class Substeps(NamedTuple):
    """Per physics substep of one control step (leading axis n_sub), float32."""

    raw: jax.Array  # (n_sub, 18) raw floor contact of each link (1: a link geom touches the floor)
    z: jax.Array  # (n_sub,) torso COM height after the substep
    vxy: jax.Array  # (n_sub, 2) torso world velocity (x, y) after the substep


def resolve_physics(name: str) -> str:
    """``auto`` → ``mujoco`` when JAX's default backend is the CPU, else ``mjx``."""
    if name not in PHYSICS:
        raise ValueError(f"physics must be one of {', '.join(PHYSICS)}, got {name!r}")
    if name == "auto":
        return "mujoco" if jax.default_backend() == "cpu" else "mjx"
    return name


def make_physics(name: str, cfg: hm.PhysicsConfig, threads: int = 0):
    """The engine ``name`` (``auto``/``mujoco``/``mjx``) for the humanoid with options ``cfg``;
    ``threads`` (C MuJoCo only): worker threads of the batch, 0 = :func:`default_threads`."""
    name = resolve_physics(name)
    _check_threads(threads)
    if name == "mujoco":
        return MujocoPhysics(hm.load_mj_model(cfg, floor_sensors=True), cfg.n_sub, threads)
    return MjxPhysics(hm.load_mj_model(cfg), cfg.n_sub)


def model_physics(name: str, mj_model: mujoco.MjModel, n_sub: int, data0: mujoco.MjData, threads: int = 0):
    """The engine ``name`` for any model ``mj_model`` started from ``data0``, ``n_sub`` physics steps
    per control step (:mod:`wfjax.envs.mujoco_task`); ``threads`` as in :func:`make_physics`."""
    name = resolve_physics(name)
    _check_threads(threads)
    if name == "mujoco":
        return MujocoPhysics(mj_model, n_sub, threads, data0=data0)
    return MjxPhysics(mj_model, n_sub, data0=data0)


def _check_threads(threads) -> None:
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ValueError(f"physics_threads must be an integer >= 1 (0: the cores shared among the CPU devices), "
                         f"got {threads!r}")


# ---------------------------------------------------------------------------------------- MJX
def import_mjx():
    """``mujoco.mjx``, without the "Failed to import warp" lines it prints when the optional MJX-Warp
    backend is absent (harmless, stack.md); anything else it prints still goes to stdout."""
    import contextlib
    import io
    import sys

    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        from mujoco import mjx
    rest = [ln for ln in buf.getvalue().splitlines() if not ln.startswith(("Failed to import warp",
                                                                            "Failed to import mujoco_warp"))]
    if rest:
        print("\n".join(rest))
    return mjx


def mjx_physics_step(m, d):
    """One MuJoCo ``implicitfast`` step whose actuator-damping derivative ignores clamped actuators.

    C MuJoCo (``mjd_actuator_vel``) drops the velocity derivative of an actuator whose force is at its
    ``forcerange`` clamp; MJX 3.17's ``implicit`` does not, which adds a fake inertia h·kv to every
    saturated joint (with kv = 1.6 and h = 1 ms, several times the link inertia). This reproduces the
    C behaviour: forward dynamics, then (M + h·diag(damping + kv·unclamped)) qacc = f.
    Actuators use joint transmission with unit gear, so their moment is a unit vector per dof.
    """
    mjx = import_mjx()
    from mujoco.mjx._src import forward as _mjx_forward  # private: clamp-aware implicit step
    from mujoco.mjx._src import support as _mjx_support

    d = mjx.forward(m, d)
    h = m.opt.timestep
    raw = (
        m.actuator_gainprm[:, 0] * d.ctrl
        + m.actuator_biasprm[:, 0]
        + m.actuator_biasprm[:, 1] * d.actuator_length
        + m.actuator_biasprm[:, 2] * d._impl.actuator_velocity
    )
    lo, hi = m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]
    unclamped = (raw > lo) & (raw < hi)
    kv = -m.actuator_biasprm[:, 2] * unclamped  # ≥ 0
    moment = d._impl.actuator_moment  # (nu, nv)
    damp = moment.T @ (kv[:, None] * moment) + jnp.diag(m.dof_damping)
    qm = _mjx_support.full_m(m, d) if _mjx_support.is_sparse(m) else d._impl.M
    qm = qm + h * damp
    qfrc = d.qfrc_smooth + d.qfrc_constraint
    c = jax.scipy.linalg.cho_factor(qm)
    qacc = jax.scipy.linalg.cho_solve(c, qfrc)
    return _mjx_forward._advance(m, d, d.act_dot, qacc)


def raw_floor_contacts(d, geom_link: jax.Array, floor_geom: int) -> jax.Array:
    """Raw per-link flag (18,) float32 of MJX data: 1 where a link geom penetrates the floor (dist ≤ 0)
    (docs/humanoid.md#contact-filter). The contacts are those of the state before the last step, as in C MuJoCo."""
    c = d._impl.contact
    g1, g2 = c.geom1, c.geom2
    with_floor = (g1 == floor_geom) | (g2 == floor_geom)
    other = jnp.where(g1 == floor_geom, g2, g1)
    link = geom_link[other]
    active = with_floor & (c.dist <= 0.0) & (link >= 0)
    onehot = (link[:, None] == jnp.arange(hm.N_LINKS)[None, :]) & active[:, None]
    return jnp.any(onehot, axis=0).astype(jnp.float32)


class MjxPhysics:
    """MuJoCo MJX, traced into the loop; the physical state is an ``mjx.Data`` (float32).

    ``data0`` None: the humanoid (standing start, per-link floor contacts, :func:`mjx_physics_step`);
    else any model started from ``data0`` and stepped by ``mjx.step`` (no contact flags: ``raw`` has
    no columns), e.g. :mod:`wfjax.envs.mujoco_task`."""

    name = "mjx"
    cpu_microbatch = 32  # XLA's CPU runtime deadlocks on larger vmapped MJX steps (wfjax.core.batching)

    def __init__(self, mj_model: mujoco.MjModel, n_sub: int, data0: mujoco.MjData | None = None):
        mjx = import_mjx()
        self.n_sub = n_sub
        self.model = mjx.put_model(mj_model)
        self._humanoid = data0 is None
        if self._humanoid:
            self._geom_link = jnp.asarray(hm.floor_contact_map(mj_model))
            self._floor = int(mj_model.geom("floor").id)
            d0 = hm.standing_data(mj_model)
        else:
            d0 = data0
        # float32 leaves, time strongly typed (avoids a second compilation, stack.md)
        self._data0 = mjx.put_data(mj_model, d0).replace(time=jnp.zeros((), jnp.float32))

    def share_cores(self, blocks: int) -> None:
        """Nothing to fit: MJX is traced into the loop (XLA's own threads)."""

    def initial(self):
        return self._data0

    def qpos(self, d) -> jax.Array:
        return d.qpos

    def qvel(self, d) -> jax.Array:
        return d.qvel

    def advance(self, d, ctrl: jax.Array):
        """``n_sub`` physics steps with PD targets ``ctrl`` (17,): (data, Substeps, finite)."""
        d = d.replace(ctrl=ctrl.astype(d.ctrl.dtype))

        def sub(d, _):
            if not self._humanoid:
                d = import_mjx().step(self.model, d)
                return d, Substeps(jnp.zeros(0, jnp.float32), d.qpos[2], d.qvel[:2])
            d = mjx_physics_step(self.model, d)
            return d, Substeps(raw_floor_contacts(d, self._geom_link, self._floor), d.qpos[2], d.qvel[:2])

        d, subs = jax.lax.scan(sub, d, None, length=self.n_sub)
        ok = jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
        return d, subs, ok

    def with_qpos_qvel(self, d, qpos, qvel):
        """The state with its positions / velocities replaced (tests and scripted starts)."""
        return d.replace(qpos=jnp.asarray(qpos, d.qpos.dtype), qvel=jnp.asarray(qvel, d.qvel.dtype))

    def start_at(self, qpos: jax.Array, qvel: jax.Array):
        """The initial state with positions / velocities ``qpos``, ``qvel`` (float32; traceable: resets)."""
        return self.with_qpos_qvel(self._data0, qpos, qvel)


# ---------------------------------------------------------------------------------- C MuJoCo
@chex.dataclass
class MjPhys:
    """One learner's C MuJoCo state in the JAX carry."""

    words: jax.Array  # (2·nstate,) uint32: the float64 mjSTATE_INTEGRATION row, bit-exact
    qpos: jax.Array  # (nq,) float32 copy of its positions (the observation reads these)
    qvel: jax.Array  # (nv,) float32 copy of its velocities


STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


class MujocoPhysics:
    """C MuJoCo in a ``mujoco.batch.Batch``, stepped by one ``pure_callback`` per control step."""

    name = "mujoco"
    cpu_microbatch = 0  # one callback for the whole batch

    def __init__(self, mj_model: mujoco.MjModel, n_sub: int, threads: int = 0, ffi: bool | None = None,
                 data0: mujoco.MjData | None = None):
        """``data0`` None: the humanoid (standing start; ``mj_model`` with its per-link floor sensors);
        else any model started from ``data0`` (its sensors, if any, give ``Substeps.raw``)."""
        self.n_sub = n_sub
        self.auto_threads = not threads  # physics_threads=0: share_cores may refit them to the run's mesh
        self.threads = int(threads) or default_threads()
        # the XLA FFI handler (no Python in the step) where it builds and JAX runs on the CPU; else
        # the pure_callback (also the path of physics=mujoco under a GPU backend: physics on the host)
        self.ffi = (jax.default_backend() == "cpu" and mj_ffi.available()) if ffi is None else bool(ffi)
        self.model = mj_model  # humanoid: with hm.load_mj_model(..., floor_sensors=True)
        if data0 is None and mj_model.nsensordata != hm.N_LINKS:
            raise ValueError("MujocoPhysics needs the model of hm.load_mj_model(cfg, floor_sensors=True)")
        m = self.model
        self.nq, self.nv, self.nu, self.nsens = m.nq, m.nv, m.nu, m.nsensordata
        self.nstate = mujoco.mj_stateSize(m, STATE_SPEC)
        self._offsets = {
            c: mujoco.mj_stateSize(m, int(STATE_SPEC) & (int(c) - 1))
            for c in (mujoco.mjtState.mjSTATE_QPOS, mujoco.mjtState.mjSTATE_QVEL, mujoco.mjtState.mjSTATE_CTRL)
        }
        d0 = hm.standing_data(m) if data0 is None else data0
        row = np.empty(self.nstate, np.float64)
        mujoco.mj_getState(m, d0, row, STATE_SPEC)
        self._phys0 = jax.device_put(MjPhys(words=row.view(np.uint32), qpos=d0.qpos.astype(np.float32),
                                            qvel=d0.qvel.astype(np.float32)))  # no XLA op (a compile) each
        self._record = ("qpos", "qvel", "sensordata") if self.nsens else ("qpos", "qvel")
        self._batches: dict[tuple[int, int], object] = {}
        self._lock = threading.Lock()

    def share_cores(self, blocks: int) -> None:
        """Fit the default threads to the run: ``blocks`` Batches that step at once, one per CPU
        device of the run's mesh (:func:`default_threads`); an explicit count is kept. Call before
        the first trace (the FFI call carries the count)."""
        if self.auto_threads:
            self.threads = default_threads(blocks)

    def batch_threads(self, nsim: int) -> int:
        """Threads of a Batch of ``nsim`` simulations: more than one per simulation would only wait
        (``mj_ffi.cc`` applies the same rule)."""
        return min(self.threads, nsim)

    def initial(self) -> MjPhys:
        return self._phys0

    def qpos(self, p: MjPhys) -> jax.Array:
        return p.qpos

    def qvel(self, p: MjPhys) -> jax.Array:
        return p.qvel

    # -- the callback ---------------------------------------------------------------------------
    # One uint32 array in (state words ‖ PD targets as float32 bits) and one out (new state words ‖
    # the float32 bits of raw contacts, heights, velocities, final qpos, qvel and the ok flag): each
    # argument and result of a pure_callback costs a conversion.
    def _out_sizes(self) -> tuple[int, ...]:
        n = self.n_sub
        return (2 * self.nstate, n * self.nsens, n, 2 * n, self.nq, self.nv, 1)

    def advance(self, p: MjPhys, ctrl: jax.Array):
        """``n_sub`` physics steps with PD targets ``ctrl`` (17,): (state, Substeps, finite). Under
        ``vmap`` the whole batch goes to C MuJoCo in one call."""
        f32, u32 = jnp.float32, jnp.uint32
        packed = jnp.concatenate([p.words, jax.lax.bitcast_convert_type(ctrl.astype(f32), u32)])
        sizes = self._out_sizes()
        shape = jax.ShapeDtypeStruct((sum(sizes),), u32)
        if self.ffi:
            out = jax.ffi.ffi_call(mj_ffi.TARGET, shape, vmap_method="broadcast_all")(
                packed, model=np.int64(mj_ffi.model_key(self.model)), nsub=np.int64(self.n_sub),
                nthread=np.int64(self.threads))
        else:
            out = jax.pure_callback(self._host_advance, shape, packed, vmap_method="broadcast_all")
        words, rest = out[:sizes[0]], jax.lax.bitcast_convert_type(out[sizes[0]:], f32)
        raw, z, vxy, qpos, qvel, ok = jnp.split(rest, np.cumsum(sizes[1:-1]))
        n = self.n_sub
        subs = Substeps(raw.reshape(n, self.nsens), z, vxy.reshape(n, 2))
        return MjPhys(words=words, qpos=qpos, qvel=qvel), subs, ok[0] > 0.5

    def _batch(self, nsim: int):
        """This thread's Batch of ``nsim`` simulations and its record buffers (scratch space: the
        state comes with each call)."""
        from mujoco import batch as mjbatch

        key = (threading.get_ident(), nsim)
        entry = self._batches.get(key)
        if entry is None:
            b = mjbatch.Batch(self.model, nsim=nsim, nthread=self.batch_threads(nsim))
            n = self.n_sub
            bufs = {"qpos": np.empty((nsim, n, self.nq)), "qvel": np.empty((nsim, n, self.nv)),
                    "sensordata": np.empty((nsim, n, self.nsens))}
            with self._lock:
                entry = self._batches.setdefault(key, (b, b.bind("ctrl"), b.warning[..., 1], bufs))
        return entry

    def _host_advance(self, packed):
        lead = packed.shape[:-1]
        w = 2 * self.nstate
        flat = np.asarray(packed).reshape(-1, w + self.nu)
        nsim = flat.shape[0]
        b, ctrl, counts, bufs = self._batch(nsim)
        b.state[:] = flat[:, :w].view(np.float64)
        ctrl[:] = flat[:, w:].view(np.float32)
        counts[...] = 0
        bad = np.zeros(nsim, bool)
        try:
            rec = b.rollout(self.n_sub, record=self._record, out={k: bufs[k] for k in self._record})
        except mujoco.batch.SimulationError as e:  # those simulations kept their state
            bad[e.ids] = True
            rec = bufs
        qpos, qvel, found = rec["qpos"], rec["qvel"], rec["sensordata"] if self.nsens else bufs["sensordata"]
        bad |= counts.reshape(nsim, -1).any(axis=1)
        bad |= ~(np.isfinite(qpos).all(axis=(1, 2)) & np.isfinite(qvel).all(axis=(1, 2)))
        out = np.empty((nsim, sum(self._out_sizes())), np.uint32)
        out[:, :w] = b.state.view(np.uint32)
        parts = [(found > 0).reshape(nsim, -1), qpos[:, :, 2], qvel[:, :, :2].reshape(nsim, -1),
                 qpos[:, -1], qvel[:, -1], (~bad)[:, None]]
        np.concatenate([a.astype(np.float32) for a in parts], axis=1, out=out[:, w:].view(np.float32))
        return out.reshape(*lead, -1)

    def start_at(self, qpos: jax.Array, qvel: jax.Array) -> MjPhys:
        """The initial state with positions / velocities ``qpos``, ``qvel`` (float32, finite; traceable:
        resets inside the compiled loop). The float64 row gets their exact values (:func:`f32_to_f64_words`)."""
        q, v = jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)
        o_q, o_v = self._offsets[mujoco.mjtState.mjSTATE_QPOS], self._offsets[mujoco.mjtState.mjSTATE_QVEL]
        words = self._phys0.words
        words = words.at[2 * o_q:2 * (o_q + self.nq)].set(f32_to_f64_words(q))
        words = words.at[2 * o_v:2 * (o_v + self.nv)].set(f32_to_f64_words(v))
        return MjPhys(words=words, qpos=q, qvel=v)

    # -- host-side helpers (tests, scripted starts) ---------------------------------------------
    def row(self, p: MjPhys) -> np.ndarray:
        """The float64 state row of one learner (host)."""
        return np.asarray(p.words).view(np.float64)

    def with_qpos_qvel(self, p: MjPhys, qpos, qvel) -> MjPhys:
        """The state with its positions / velocities replaced (host-side; tests and scripted starts)."""
        row = self.row(p).copy()
        o_q, o_v = self._offsets[mujoco.mjtState.mjSTATE_QPOS], self._offsets[mujoco.mjtState.mjSTATE_QVEL]
        row[o_q:o_q + self.nq] = np.asarray(qpos, np.float64)
        row[o_v:o_v + self.nv] = np.asarray(qvel, np.float64)
        return MjPhys(words=jnp.asarray(row.view(np.uint32)), qpos=jnp.asarray(row[o_q:o_q + self.nq], jnp.float32),
                      qvel=jnp.asarray(row[o_v:o_v + self.nv], jnp.float32))


def f32_to_f64_words(x: jax.Array) -> jax.Array:
    """The little-endian uint32 word pairs (2n,) of the float64 values of float32 ``x`` (n,), exact,
    without float64 in JAX: sign and mantissa kept, exponent rebiased (subnormals become ±0; finite
    inputs only). ``np.float64(x).view(np.uint32)`` on the host."""
    b = jax.lax.bitcast_convert_type(jnp.asarray(x, jnp.float32), jnp.uint32)
    sign = b & jnp.uint32(0x80000000)
    exp = (b >> 23) & jnp.uint32(0xFF)
    mant = b & jnp.uint32(0x7FFFFF)
    normal = exp != 0
    hi = jnp.where(normal, sign | ((exp + jnp.uint32(1023 - 127)) << 20) | (mant >> 3), sign)
    lo = jnp.where(normal, (mant & jnp.uint32(7)) << 29, jnp.uint32(0))
    return jnp.stack([lo, hi], axis=-1).reshape(-1)


def default_threads(blocks: int | None = None) -> int:
    """Worker threads of ``physics_threads=0``: the usable cores shared out among ``blocks`` Batches
    that step at once. With ``cpu_devices=N`` every device of the run's mesh steps its own block of
    learners in its own Batch, so N Batches of ``cores // N`` threads fill the machine without
    oversubscribing it (a Batch of fewer simulations uses one thread per simulation). ``blocks``
    defaults to JAX's CPU devices; under another backend (physics on the host) the CPU devices run
    nothing, so one Batch gets every core."""
    if blocks is None:
        blocks = len(jax.devices("cpu")) if jax.default_backend() == "cpu" else 1
    return max(1, usable_cores() // max(1, blocks))
