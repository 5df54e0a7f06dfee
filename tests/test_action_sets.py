"""Action sets: DCOB (§III-B), WF-DCOB (§III-C/D: eq. 13 projection, interval clamp, eq. 16 init) and
plain wire-fitting, checked against numpy re-derivations."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wfjax.core import ngnet, wirefit
from wfjax.core.action_sets import DCOB, WFDCOB, WireFitting
from wfjax.core.schema import DCOBConfig, WFConfig, WFDCOBConfig

FAST = settings(max_examples=60, deadline=None)

CP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], np.float32)  # Q = (x0, x2) of a 3-D state
CD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
DT = 0.01
RANGES = ((0.1, 0.5), (0.05, 0.1), (0.2, 0.3))


def make_net(seed=0, K=6):
    rng = np.random.default_rng(seed)
    mu = rng.uniform(-1, 1, size=(K, 3))
    A = rng.normal(size=(K, 3, 3))
    sigma = 0.02 * (A @ np.swapaxes(A, 1, 2) / 3 + 0.3 * np.eye(3))
    return ngnet.from_covariances(mu, sigma)


NET = make_net()
MU_Q = np.asarray(NET.mu, np.float64) @ CP.T.astype(np.float64)  # C_p μ_k
MU_DQ = np.asarray(NET.mu, np.float64) @ CD.T.astype(np.float64)


def np_dn(norm, floor):
    """Brute-force eq. (15) in Q-space with the footnote's floor."""
    K = MU_Q.shape[0]
    sig = np.linalg.inv(np.asarray(NET.prec, np.float64))
    out = np.empty(K)
    for k in range(K):
        diffs = np.delete(MU_Q, k, axis=0) - MU_Q[k]
        nn = (np.sqrt((diffs**2).sum(1)) if norm == "l2" else np.abs(diffs).max(1)).min()
        e = np.linalg.eigvalsh(CP @ sig[k] @ CP.T).max()
        out[k] = max(nn, e if floor == "eig" else math.sqrt(e))
    return out


def np_norm(v, norm):
    return float(np.sqrt(np.sum(v * v)) if norm == "l2" else np.max(np.abs(v)))


GEOMETRY = dict(net=NET, cp_matrix=CP, cd_matrix=CD, dt=DT, max_action_steps=200)


def wfdcob(**kw):
    return WFDCOB.from_config(WFDCOBConfig(**{"interval_ranges": RANGES, **kw}), **GEOMETRY)


def dcob(**kw):
    return DCOB.from_config(DCOBConfig(**{"intervals": (0.2, 0.3, 0.4), **kw}), **GEOMETRY)


def expected_steps(T, dn_x, d, dt, max_steps, abbreviate=True):
    T_n = dn_x / d * T if (abbreviate and dn_x < d) else T
    lo = min(max(math.ceil(T_n / dt - 1e-3), 1), max_steps)
    hi = min(max(math.ceil(T_n / dt + 1e-3), 1), max_steps)
    return T_n, {lo, hi}


# ----------------------------------------------------------------------------------------------
# WF-DCOB


def test_wfdcob_init_eq16():
    aset = wfdcob()
    params = aset.init_params(jax.random.PRNGKey(0))
    K, NI = NET.size, len(RANGES)
    assert aset.n_choices == K * NI
    assert params.theta.shape == (K * NI, K) and params.U.shape == (K * NI, 1 + 2)
    assert np.all(np.asarray(params.theta) == 0.0)
    U = np.asarray(params.U, np.float64)
    for k in range(K):
        for r, (gs, ge) in enumerate(RANGES):
            i = k * NI + r
            assert U[i, 0] == pytest.approx((gs + ge) / 2, rel=1e-6)
            np.testing.assert_allclose(U[i, 1:], MU_Q[k], rtol=1e-6, atol=1e-7)
            np.testing.assert_allclose(np.asarray(aset.control(params, i)), U[i], rtol=1e-7)


@pytest.mark.parametrize("norm,floor", [("l2", "eig"), ("max", "std"), ("max", "eig"), ("l2", "std")])
def test_action_set_dn_is_eq15_in_q_space(norm, floor):
    aset = wfdcob(norm=norm, dn_floor=floor)
    np.testing.assert_allclose(np.asarray(aset.dn, np.float64), np_dn(norm, floor), rtol=1e-5)


@given(seed=st.integers(0, 2**31 - 1), Fn=st.sampled_from([0.5, 1.0, 2.0]), norm=st.sampled_from(["l2", "max"]),
       spread=st.sampled_from([0.05, 0.5, 3.0]))
@FAST
def test_wfdcob_projection_eq13_and_interval_clamp(seed, Fn, norm, spread):
    aset = wfdcob(Fn=Fn, norm=norm, dn_floor="std")
    rng = np.random.default_rng(seed)
    p0 = aset.init_params(jax.random.PRNGKey(0))
    W = aset.n_choices
    theta = rng.normal(size=(W, NET.size)).astype(np.float32)
    U = np.asarray(p0.U, np.float64).copy()
    U[:, 0] = rng.uniform(-0.5, 1.0, size=W)
    U[:, 1:] += spread * rng.normal(size=(W, 2))
    U = U.astype(np.float32)
    out = aset.project(wirefit.Wires(jnp.asarray(theta), jnp.asarray(U)))
    np.testing.assert_array_equal(np.asarray(out.theta), theta)
    Uo = np.asarray(out.U, np.float64)
    dn = np_dn(norm, "std")
    for i in range(W):
        k, r = divmod(i, len(RANGES))
        gs, ge = RANGES[r]
        assert Uo[i, 0] == pytest.approx(min(max(float(U[i, 0]), gs), ge), rel=1e-6)
        c = MU_Q[k]
        radius = Fn * dn[k]
        diff = U[i, 1:].astype(np.float64) - c
        dist = np_norm(diff, norm)
        if dist > radius * (1 + 1e-5):
            # moved radially onto the ball: norm = radius, same direction
            new = Uo[i, 1:] - c
            assert np_norm(new, norm) == pytest.approx(radius, rel=1e-4)
            np.testing.assert_allclose(new, diff * (radius / dist), rtol=1e-4, atol=1e-6)
        elif dist < radius * (1 - 1e-5):
            # inside: untouched (up to the float32 rounding of c + (U - c))
            np.testing.assert_allclose(np.asarray(out.U[i, 1:]), U[i, 1:], rtol=0, atol=4e-7)
    # idempotent
    again = aset.project(out)
    np.testing.assert_allclose(np.asarray(again.U), np.asarray(out.U), rtol=1e-6, atol=1e-6)


def test_wfdcob_projection_example():
    """A hand-made case in L2 with F_n = 1: target 2·d_n(0) away along +x0 lands at d_n(0)."""
    aset = wfdcob(norm="l2", dn_floor="eig")
    p = aset.init_params(jax.random.PRNGKey(0))
    dn0 = float(np_dn("l2", "eig")[0])
    U = np.asarray(p.U).copy()
    U[0, 1:] = MU_Q[0] + np.array([2 * dn0, 0.0])  # wire 0 (BF 0, range 0) pushed out
    U[1, 1:] = MU_Q[0] + np.array([0.0, 0.5 * dn0])  # wire 1 (BF 0, range 1) inside
    U[0, 0], U[1, 0], U[2, 0] = 0.7, 0.07, 0.01  # above, inside, below their ranges
    out = np.asarray(aset.project(wirefit.Wires(p.theta, jnp.asarray(U))).U, np.float64)
    np.testing.assert_allclose(out[0, 1:], MU_Q[0] + np.array([dn0, 0.0]), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(out[1, 1:], U[1, 1:], rtol=1e-7)
    np.testing.assert_allclose(out[:3, 0], [0.5, 0.07, 0.2], rtol=1e-6)


@pytest.mark.parametrize("project_norm", [None, "l2", "max"])
def test_wfdcob_projection_norm_example(project_norm):
    """Max-norm d_n^Q (the reference maze) with the eq. (13) ball in ``project_norm`` (None: the
    max-norm of d_n): a target pushed diagonally by 0.9·d_n per axis lies inside the max-norm ball
    (untouched) but outside the L2 disc of the same radius (pulled back to L2 norm d_n, same
    direction: the reference module's default norm, docs/algorithms.md#wf-dcob-constraints)."""
    aset = wfdcob(norm="max", dn_floor="std", project_norm=project_norm)
    p = aset.init_params(jax.random.PRNGKey(0))
    dn0 = float(np_dn("max", "std")[0])
    U = np.asarray(p.U, np.float64).copy()
    U[0, 1:] = MU_Q[0] + 0.9 * dn0 * np.array([1.0, -1.0])
    out = np.asarray(aset.project(wirefit.Wires(p.theta, jnp.asarray(U, jnp.float32))).U, np.float64)
    if project_norm == "l2":
        want = MU_Q[0] + dn0 * np.array([1.0, -1.0]) / math.sqrt(2.0)
    else:
        want = U[0, 1:]
    np.testing.assert_allclose(out[0, 1:], want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(out[1:], np.asarray(p.U)[1:], rtol=1e-6, atol=1e-7)  # the others at init


def q_and_grad(aset, params, phi, i, u):
    """Q(x, u) and the full gradient ∇_θ Q(x, u) from the factored form the training loop uses
    (``value_factors``, then ``grad_tree``)."""
    Q, dq, rest = aset.value_factors(params, aset.choice_values(params, phi), i, u)
    return Q, aset.grad_tree(dq, phi, rest)


def test_wfdcob_q_and_grad_is_wirefit():
    aset = wfdcob()
    p = aset.init_params(jax.random.PRNGKey(0))
    rng = np.random.default_rng(1)
    p = wirefit.Wires(jnp.asarray(rng.normal(size=p.theta.shape), jnp.float32), p.U)
    phi = aset.features(jnp.array([0.1, -0.2, 0.3]))
    u = aset.control(p, 4)
    Q, g = q_and_grad(aset, p, phi, 4, u)
    auto_Q, auto = jax.value_and_grad(wirefit.value)(p, phi, u, aset.C, aset.eps)
    assert float(Q) == pytest.approx(float(auto_Q))
    np.testing.assert_allclose(np.asarray(g.theta), np.asarray(auto.theta), rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(np.asarray(aset.choice_values(p, phi)), np.asarray(p.theta @ phi), rtol=1e-6)


# ----------------------------------------------------------------------------------------------
# Execution: begin / command


def _run_commands(aset, exe, q_now, n):
    cmds = []
    for j in range(n):
        cmds.append(np.asarray(aset.command(exe.replace(j=jnp.int32(j)), q_now), np.float64))
    return np.array(cmds)


@pytest.mark.parametrize("interval_from", ["centre", "target"])
@pytest.mark.parametrize("norm", ["l2", "max"])
def test_wfdcob_begin_command_abbreviation(interval_from, norm):
    aset = wfdcob(norm=norm, interval_unit_from=interval_from)
    p = aset.init_params(jax.random.PRNGKey(0))
    # move the targets off their centres (inside the ball) so "centre" and "target" differ
    rng = np.random.default_rng(5)
    U = np.asarray(p.U).copy()
    U[:, 1:] += 0.3 * np.asarray(aset.dn)[np.repeat(np.arange(NET.size), len(RANGES))][:, None] * rng.uniform(
        -1, 1, size=(aset.n_choices, 2))
    p = aset.project(wirefit.Wires(p.theta, jnp.asarray(U, jnp.float32)))
    dn = np_dn(norm, "eig")
    checked_abbrev = checked_full = 0
    for trial in range(12):
        x = rng.uniform(-1.2, 1.2, size=3).astype(np.float32)
        q_now = jnp.asarray(CP @ x)
        phi = aset.features(jnp.asarray(x))
        i = int(rng.integers(aset.n_choices))
        exe = aset.begin(p, i, q_now, phi)
        g = float(p.U[i, 0])
        qf = np.asarray(p.U[i, 1:], np.float64)
        k = i // len(RANGES)
        ref = MU_Q[k] if interval_from == "centre" else qf
        q0 = np.asarray(q_now, np.float64)
        T = g * np.abs(ref - q0).max()
        assert float(exe.T) == pytest.approx(T, rel=1e-5)
        np.testing.assert_allclose(np.asarray(exe.qf), qf, rtol=1e-6)
        np.testing.assert_array_equal(np.asarray(exe.dqf), 0.0)  # WF-DCOB: C_d(μ_k) -> 0
        dn_x = float(np.asarray(phi, np.float64) @ dn)
        d = np_norm(qf - q0, norm)
        T_n, allowed = expected_steps(T, dn_x, d, DT, 200)
        n = int(exe.n)
        assert n in allowed, (n, T_n)
        if dn_x < d:
            checked_abbrev += 1
        else:
            checked_full += 1
        if T < 1e-6:
            continue
        cmds = _run_commands(aset, exe, q_now, n)
        # first command: one step along the cubic, strictly towards the target
        frac = 1 - (1 - min(DT / T, 1.0)) ** 3
        np.testing.assert_allclose(cmds[0], q0 + (qf - q0) * frac, rtol=1e-4, atol=1e-6)
        assert np.dot(cmds[0] - q0, qf - q0) > 0
        # all commands lie on the segment q0 -> qf, approaching the target monotonically
        dist = np.array([np.linalg.norm(c - qf) for c in cmds])
        assert np.all(np.diff(dist) <= 1e-6)
        assert dist[-1] <= np.linalg.norm(q0 - qf) + 1e-7
        for c in cmds:
            s = np.dot(c - q0, qf - q0) / np.dot(qf - q0, qf - q0)
            assert -1e-6 <= s <= 1 + 1e-6
            np.testing.assert_allclose(c, q0 + s * (qf - q0), atol=1e-5)
    assert checked_abbrev > 0  # the abbreviation branch was exercised (the full branch: next test)


def test_wfdcob_not_abbreviated_near_target_and_switch_off():
    aset = wfdcob(norm="max")
    p = aset.init_params(jax.random.PRNGKey(0))
    i = 3  # BF 1, range (0.1, 0.5): g = 0.3
    k = i // len(RANGES)
    qf = MU_Q[k]
    x = np.asarray(NET.mu[k], np.float64) + np.array([0.05, 0.4, -0.03])  # x1 is not in Q
    q_now = jnp.asarray(CP @ x, jnp.float32)
    phi = aset.features(jnp.asarray(x, jnp.float32))
    exe = aset.begin(p, i, q_now, phi)
    T = 0.3 * 0.05
    assert float(exe.T) == pytest.approx(T, rel=1e-4)
    assert float(np.asarray(phi) @ np.asarray(aset.dn)) > 0.05  # d_n(x) >= d: full interval
    assert int(exe.n) == math.ceil(T / DT)  # 1.5 -> 2 steps
    # far away, with the abbreviation switched off: ceil(T/dt)
    off = wfdcob(norm="max", abbreviate=False)
    x = np.array([-1.0, 0.0, 1.0])
    q_now = jnp.asarray(CP @ x, jnp.float32)
    exe = off.begin(p, i, q_now, off.features(jnp.asarray(x, jnp.float32)))
    T = 0.3 * np.abs(qf - CP @ x).max()
    assert int(exe.n) in expected_steps(T, 0.0, 1.0, DT, 200, abbreviate=False)[1]


def test_wfdcob_zero_interval_single_step():
    """At the target (δC_p = 0) the action is one step long and commands the target itself."""
    aset = wfdcob()
    p = aset.init_params(jax.random.PRNGKey(0))
    q_now = jnp.asarray(MU_Q[2], jnp.float32)
    exe = aset.begin(p, 2 * len(RANGES), q_now, aset.features(NET.mu[2]))
    assert int(exe.n) == 1
    np.testing.assert_allclose(np.asarray(aset.command(exe, q_now)), MU_Q[2], rtol=1e-6, atol=1e-7)


# ----------------------------------------------------------------------------------------------
# DCOB


def test_dcob_control_and_index_mapping():
    aset = dcob()
    NI = 3
    assert aset.n_choices == NET.size * NI
    theta = aset.init_params(jax.random.PRNGKey(0))
    assert theta.shape == (NET.size * NI, NET.size) and np.all(np.asarray(theta) == 0)
    for i in range(aset.n_choices):
        k, l = divmod(i, NI)
        u = np.asarray(aset.control(theta, i), np.float64)
        assert u[0] == pytest.approx((0.2, 0.3, 0.4)[l], rel=1e-6)
        np.testing.assert_allclose(u[1:], MU_Q[k], rtol=1e-6, atol=1e-7)
    assert aset.project(theta) is theta


def test_dcob_q_and_grad_one_hot():
    aset = dcob()
    rng = np.random.default_rng(2)
    theta = jnp.asarray(rng.normal(size=(aset.n_choices, NET.size)), jnp.float32)
    phi = aset.features(jnp.array([0.2, 0.0, -0.4]))
    for i in (0, 7, aset.n_choices - 1):
        q, g = q_and_grad(aset, theta, phi, i, aset.control(theta, i))
        assert float(q) == pytest.approx(float(np.asarray(theta)[i] @ np.asarray(phi)), rel=1e-5)
        want = np.zeros((aset.n_choices, NET.size), np.float32)
        want[i] = np.asarray(phi)
        np.testing.assert_array_equal(np.asarray(g), want)
        # and it is the autodiff gradient of the linear value
        auto = jax.grad(lambda t: aset.choice_values(t, phi)[i])(theta)
        np.testing.assert_allclose(np.asarray(auto), want, rtol=1e-6)


def test_dcob_begin_uses_centre_and_cd():
    aset = dcob(norm="max")
    theta = aset.init_params(jax.random.PRNGKey(0))
    x = np.array([0.9, 0.0, -0.9], np.float32)
    q_now = jnp.asarray(CP @ x)
    phi = aset.features(jnp.asarray(x))
    i = 4 * 3 + 1  # BF 4, g = 0.3
    exe = aset.begin(theta, i, q_now, phi)
    T = 0.3 * np.abs(MU_Q[4] - CP @ x).max()
    assert float(exe.T) == pytest.approx(T, rel=1e-5)
    np.testing.assert_allclose(np.asarray(exe.qf), MU_Q[4], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.asarray(exe.dqf), MU_DQ[4], rtol=1e-6, atol=1e-7)
    dn_x = float(np.asarray(phi, np.float64) @ np_dn("max", "eig"))
    d = np.abs(MU_Q[4] - CP @ x).max()
    assert int(exe.n) in expected_steps(T, dn_x, d, DT, 200)[1]
    c0 = np.asarray(aset.command(exe, q_now), np.float64)
    assert np.dot(c0 - CP @ x, MU_Q[4] - CP @ x) > 0


def test_dcob_state_abbreviation_distance_and_hold_first():
    """abbreviate_distance="state": d = ||μ_k − x|| over the whole state (the reference crawl DCOB's
    quirk); hold_first: the first command is the current position, then q^d(j δt)."""
    x = np.array([0.9, 0.7, -0.9], np.float32)
    q_now = jnp.asarray(CP @ x)
    i = 4 * 3 + 1
    for ad in ("joints", "state"):
        aset = dcob(abbreviate_distance=ad)
        phi = aset.features(jnp.asarray(x))
        exe = aset.begin(aset.init_params(jax.random.PRNGKey(0)), i, q_now, phi, jnp.asarray(x))
        T = 0.3 * np.abs(MU_Q[4] - CP @ x).max()
        dn_x = float(np.asarray(phi, np.float64) @ np_dn("l2", "eig"))
        d = np.linalg.norm(np.asarray(NET.mu[4], np.float64) - x) if ad == "state" else np.linalg.norm(MU_Q[4] - CP @ x)
        assert int(exe.n) in expected_steps(T, dn_x, d, DT, 200)[1]
    with pytest.raises(ValueError, match="needs the state x"):
        dcob(abbreviate_distance="state").begin(None, i, q_now, phi)
    aset = dcob(hold_first=True)
    exe = aset.begin(aset.init_params(jax.random.PRNGKey(0)), i, q_now, phi)
    np.testing.assert_allclose(np.asarray(aset.command(exe, q_now)), CP @ x, atol=1e-6)
    later = aset.command(exe.replace(j=jnp.int32(2)), q_now)
    ref = dcob().command(exe.replace(j=jnp.int32(1)), q_now)
    np.testing.assert_allclose(np.asarray(later), np.asarray(ref), atol=1e-7)


# ----------------------------------------------------------------------------------------------
# Plain wire-fitting


def wf(**kw):
    """Plain wire-fitting on the asymmetric box [LO, HI] (from_config makes symmetric ones)."""
    aset = WireFitting.from_config(WFConfig(**{"wires": 20, **kw}), **GEOMETRY)
    return dataclasses.replace(aset, u_low=(-0.03, -0.02), u_high=(0.03, 0.05))


LO, HI = np.array([-0.03, -0.02]), np.array([0.03, 0.05])


def _to_control(aset, U):
    """Wire units -> control units: identity in raw mode, the box's affine map when normalised."""
    if getattr(aset, "normalized", False):
        return (HI + LO) / 2 + np.asarray(U, np.float64) * (HI - LO) / 2
    return np.asarray(U, np.float64)


def _wire_box(aset):
    return (-np.ones(2), np.ones(2)) if getattr(aset, "normalized", False) else (LO, HI)


@pytest.mark.parametrize("normalized", [True, False])
@pytest.mark.parametrize("seed", [0, 1])
def test_wirefitting_init_inside_box_and_projection(seed, normalized):
    aset = wf(normalized=normalized)
    p = aset.init_params(jax.random.PRNGKey(seed))
    U = np.asarray(p.U)
    assert U.shape == (20, 2) and p.theta.shape == (20, NET.size)
    assert np.all(np.asarray(p.theta) == 0)
    lo, hi = _wire_box(aset)
    assert np.all(U >= lo - 1e-7) and np.all(U <= hi + 1e-7)
    assert np.unique(U[:, 0]).size == 20  # random, not all equal
    # the controls they stand for lie in the control-input box [u_low, u_high]
    ctrl = _to_control(aset, U)
    assert np.all(ctrl >= LO - 1e-7) and np.all(ctrl <= HI + 1e-7)
    # and they spread over most of it (uniform draw)
    assert np.all(ctrl.max(0) - ctrl.min(0) > 0.5 * (HI - LO))
    rng = np.random.default_rng(seed)
    wild = rng.uniform(-3 * np.abs(hi).max(), 3 * np.abs(hi).max(), size=(20, 2)).astype(np.float32)
    out = np.asarray(aset.project(wirefit.Wires(p.theta, jnp.asarray(wild))).U)
    np.testing.assert_allclose(out, np.clip(wild, lo, hi), rtol=1e-6)


@pytest.mark.parametrize("normalized", [True, False])
def test_wirefitting_begin_and_command(normalized):
    aset = wf(T_wf=0.1, normalized=normalized)
    p = aset.init_params(jax.random.PRNGKey(3))
    q_now = jnp.array([0.1, -0.3])
    exe = aset.begin(p, 5, q_now, aset.features(jnp.zeros(3)))
    assert int(exe.n) == 10
    q2 = jnp.array([0.4, 0.2])  # the offset is applied to the position at each step (eq. 33)
    np.testing.assert_allclose(np.asarray(aset.command(exe, q2), np.float64),
                               np.asarray(q2, np.float64) + _to_control(aset, p.U[5]), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(np.asarray(aset.control(p, 5)), np.asarray(p.U[5]))
