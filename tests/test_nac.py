"""Natural actor-critic pieces (wfjax.core.nac), each against an independent reference: the natural
gradient of a linear-Gaussian bandit in closed form and by float64 numpy least squares; compatible
features against jax.grad and finite differences; LSTD(λ) against numpy Bellman solutions and an
independent numpy loop; the constraints of eq. (13) and I_R for every sampled action and after every
actor update (hypothesis, checked by WF-DCOB's own projection); the log-density against scipy."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from wfjax.core import nac, ngnet, wirefit
from wfjax.core.action_sets import WFDCOB
from wfjax.core.schema import ConfigError, WFDCOBConfig

FAST = settings(max_examples=25, deadline=None)

CP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], np.float32)
CD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
RANGES = ((0.1, 0.5), (0.05, 0.1), (0.2, 0.3))


def make_net(seed=0, K=6):
    rng = np.random.default_rng(seed)
    mu = rng.uniform(-1, 1, size=(K, 3))
    A = rng.normal(size=(K, 3, 3))
    return ngnet.from_covariances(mu, 0.02 * (A @ np.swapaxes(A, 1, 2) / 3 + 0.3 * np.eye(3)))


NET = make_net()
GEOMETRY = dict(net=NET, cp_matrix=CP, cd_matrix=CD, dt=0.01, max_action_steps=200)


def wfdcob(norm="l2"):
    return WFDCOB.from_config(WFDCOBConfig(interval_ranges=RANGES, project_norm=norm), **GEOMETRY)


# -- (a) the natural gradient of a linear-Gaussian contextual bandit ---------------------------------------
def bandit(seed, n, W, M, sigma):
    """x ~ U[-1, 1]², φ = (1, x), z ~ N(Wφ, σ²I), r = −||z − Mφ||² (γ = 0: one step). Natural
    gradient in closed form: ∇_W J = 2(M − W)E[φφᵀ], F = E[φφᵀ] ⊗ I/σ², so F⁻¹∇J = 2σ²(M − W)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(n, 2))
    phi = np.concatenate([np.ones((n, 1)), x], axis=1)
    z = phi @ W.T + sigma * rng.normal(size=(n, W.shape[0]))
    r = -np.sum((z - phi @ M.T) ** 2, axis=1)
    return phi, z, r


def test_natural_gradient_of_a_linear_gaussian_bandit():
    sigma, n = 0.5, 40000
    rng = np.random.default_rng(1)
    W = rng.normal(size=(2, 3)) * 0.3
    M = rng.normal(size=(2, 3))
    phi, z, r = bandit(2, n, W, M, sigma)
    W1 = jnp.asarray(W[None], jnp.float32)  # one choice

    def step(stats, row):
        p, zz, rr = row
        psi = nac.compatible_features(zz, W1, 0, p, sigma)
        f, fn = nac.nac_features(p, jnp.zeros_like(p), psi)
        return nac.lstd_step(stats, f, fn, rr, 0.0, 0.9), None

    stats, _ = jax.lax.scan(jax.jit(step), nac.lstd_init(3 + 6),
                            tuple(jnp.asarray(a, jnp.float32) for a in (phi, z, r)))
    v, w = nac.natural_gradient(stats, 3)
    # independent reference 1: the same regression r ≈ vᵀφ + wᵀψ by float64 numpy least squares
    psi_np = ((z - phi @ W.T) / sigma**2)[:, :, None] * phi[:, None, :]
    X = np.concatenate([phi, psi_np.reshape(n, -1)], axis=1)
    ref = np.linalg.lstsq(X, r, rcond=None)[0]
    np.testing.assert_allclose(np.asarray(w), ref[3:], rtol=2e-3, atol=2e-3)
    # independent reference 2: the closed form (sampling error ~ 1/sqrt(n))
    np.testing.assert_allclose(np.asarray(w).reshape(2, 3), 2 * sigma**2 * (M - W), atol=0.05)
    # one actor step of size 1/(2σ²) lands on the optimum: W + (M − W) = M
    W2, _, _, _ = nac.actor_update(W1, stats, 1 / (2 * sigma**2), 0.5, 0.0)
    np.testing.assert_allclose(np.asarray(W2[0]), M, atol=0.1)


# -- (b) compatible features -----------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(4, 3, 6), (3, 6)], ids=["per_choice", "shared"])
def test_compatible_features_are_grad_log_pi(shape):
    rng = np.random.default_rng(3)
    W = jnp.asarray(rng.normal(size=shape), jnp.float32)
    phi = ngnet.features(NET, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32))
    z = jnp.asarray(rng.normal(size=3), jnp.float32)
    sigma, i = 0.7, 2
    psi = nac.compatible_features(z, W, i, phi, sigma)
    g = jax.grad(nac.log_prob, argnums=1)(z, W, i, phi, sigma)
    np.testing.assert_allclose(np.asarray(psi), np.asarray(g), rtol=1e-5, atol=1e-6)
    if len(shape) == 3:
        assert np.all(np.asarray(psi)[[0, 1, 3]] == 0)
    # central differences of the hand density in float64 (quadratic in W: exact up to rounding)
    Wn, zn, pn = (np.asarray(a, np.float64) for a in (W, z, phi))

    def logp(Wx):
        d = zn - (Wx[i] if Wx.ndim == 3 else Wx) @ pn
        return -0.5 * d @ d / sigma**2 - 3 * math.log(sigma) - 1.5 * math.log(2 * math.pi)

    fd = np.zeros_like(Wn)
    h = 1e-3
    for idx in np.ndindex(Wn.shape):
        e = np.zeros_like(Wn)
        e[idx] = h
        fd[idx] = (logp(Wn + e) - logp(Wn - e)) / (2 * h)
    np.testing.assert_allclose(np.asarray(psi), fd, rtol=1e-4, atol=1e-5)


# -- (e) the log-density ---------------------------------------------------------------------------------------
def test_log_prob_matches_scipy():
    rng = np.random.default_rng(4)
    W = jnp.asarray(rng.normal(size=(2, 3, 6)), jnp.float32)
    phi = ngnet.features(NET, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32))
    for sigma in (0.05, 0.5, 2.0):
        z = np.asarray(nac.mean(W, 1, phi)) + sigma * rng.normal(size=3)
        ref = scipy.stats.multivariate_normal.logpdf(z, np.asarray(nac.mean(W, 1, phi), np.float64),
                                                     sigma**2 * np.eye(3))
        got = float(nac.log_prob(jnp.asarray(z, jnp.float32), W, 1, phi, sigma))
        assert got == pytest.approx(ref, rel=1e-5, abs=1e-4)


# -- (c) the critic's fixed point ------------------------------------------------------------------------------
def run_lstd(s, s2, rewards, discounts, feats, lam):
    """LSTD(λ) over transitions (s → s2, r, γ) with value features only (no actor): feats[s] = φ(s)."""
    F = jnp.asarray(feats, jnp.float32)

    def step(stats, row):
        a, b, r, g = row
        return nac.lstd_step(stats, F[a], F[b], r, g, lam), None

    rows = (jnp.asarray(s), jnp.asarray(s2), jnp.asarray(rewards, jnp.float32), jnp.asarray(discounts, jnp.float32))
    stats, _ = jax.lax.scan(step, nac.lstd_init(F.shape[1]), rows)
    return stats


@pytest.mark.parametrize("lam", [0.0, 0.5, 0.9, 1.0])
def test_lstd_deterministic_chain_gives_true_values(lam):
    """Chain 0 → 1 → … → 4 → terminal, rewards r_s, γ = 0.9: V = (I − γP)⁻¹ r solved in numpy."""
    n, gamma, episodes = 5, 0.9, 3
    r = np.array([0.1, -0.2, 0.3, 0.0, 1.0])
    P = np.diag(np.ones(n - 1), 1)  # the last state terminates
    V = np.linalg.solve(np.eye(n) - gamma * P, r)
    s = np.tile(np.arange(n), episodes)
    s2 = s + 1  # state n: terminal (zero features)
    g = np.where(s2 == n, 0.0, gamma)  # γ once per action, 0 into the terminal state
    feats = np.concatenate([np.eye(n), np.zeros((1, n))])
    stats = run_lstd(s, s2, np.tile(r, episodes), g, feats, lam)
    np.testing.assert_allclose(np.asarray(nac.lstd_solve(stats)), V, rtol=1e-5, atol=1e-5)


def test_tabular_lstd0_is_the_certainty_equivalent_value():
    """Tabular LSTD(0) equals the value of the empirical (maximum-likelihood) model (Boyan 2002):
    a random 4-state chain with terminal exits, the model counted and solved in float64 numpy."""
    rng = np.random.default_rng(5)
    n, gamma, T = 4, 0.9, 3000
    P = rng.dirichlet(np.ones(n + 1), size=n)  # column n: terminate
    R = rng.normal(size=n)
    s, s2 = np.zeros(T, int), np.zeros(T, int)
    cur = 0
    for t in range(T):
        s[t], s2[t] = cur, rng.choice(n + 1, p=P[cur])
        cur = 0 if s2[t] == n else s2[t]  # restart at 0 after a terminal transition
    r = R[s] + 0.1 * rng.normal(size=T)
    g = np.where(s2 == n, 0.0, gamma)
    feats = np.concatenate([np.eye(n), np.zeros((1, n))])
    stats = run_lstd(s, s2, r, g, feats, 0.0)
    counts = np.zeros((n, n + 1))
    np.add.at(counts, (s, s2), 1.0)
    Phat = counts[:, :n] / counts.sum(1, keepdims=True)
    Rhat = np.bincount(s, r, n) / counts.sum(1)
    V = np.linalg.solve(np.eye(n) - gamma * Phat, Rhat)
    np.testing.assert_allclose(np.asarray(nac.lstd_solve(stats)), V, rtol=1e-3, atol=1e-3)


def test_lstd_lambda_matches_an_independent_numpy_loop():
    """Linear (non-tabular) features: the JAX statistics equal a float64 numpy LSTD(λ) loop."""
    rng = np.random.default_rng(6)
    n, T, lam = 6, 400, 0.7
    feats = rng.normal(size=(n, 3))
    states = rng.integers(0, n, size=T + 1)
    rewards = rng.normal(size=T)
    discounts = np.where(rng.uniform(size=T) < 0.1, 0.0, 0.9)
    stats = run_lstd(states[:-1], states[1:], rewards, discounts, feats, lam)
    A, b, e = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
    for t in range(T):
        f, f2 = feats[states[t]], feats[states[t + 1]]
        e = e + f
        A += np.outer(e, f - discounts[t] * f2)
        b += e * rewards[t]
        e = discounts[t] * lam * e
    np.testing.assert_allclose(np.asarray(stats.A), A, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(np.asarray(nac.lstd_solve(stats)), np.linalg.solve(A, b), rtol=1e-3, atol=1e-3)


# -- (d) constraints for every sampled action and after every actor update ------------------------------------
PROJECT = {}


def inside(aset, reg, i, u, norm):
    """u inside choice i's region by the hand test, and WF-DCOB's own ``project`` leaves it in place."""
    c, R = np.asarray(reg.centre[i]), float(reg.radius[i])
    d = np.asarray(u[1:]) - c
    dist = np.max(np.abs(d)) if norm == "max" else np.linalg.norm(d)
    ok = float(reg.g_lo[i]) <= float(u[0]) <= float(reg.g_hi[i]) and dist <= R * (1 + 1e-5)
    params = aset.init_params(None)
    if norm not in PROJECT:
        PROJECT[norm] = jax.jit(aset.project)
    moved = PROJECT[norm](wirefit.Wires(params.theta, params.U.at[i].set(u)))
    return ok and np.allclose(np.asarray(moved.U[i]), np.asarray(u), rtol=1e-5, atol=1e-6)


LSTD_STEP = jax.jit(lambda st, f, fn, r: nac.lstd_step(st, f, fn, r, 0.9, 0.9))
JITTED = {norm: (jax.jit(lambda k, W, reg, i, p, s, n=norm: nac.sample(k, W, reg, i, p, s, n)),
                 jax.jit(lambda W, reg, i, p, n=norm: nac.greedy(W, reg, i, p, n)),
                 jax.jit(lambda W, stats: nac.actor_update(W, stats, 0.5, 0.9, 1e-2)[:2]))
          for norm in ("l2", "max")}


@pytest.mark.slow
@FAST
@given(seed=st.integers(0, 2**31 - 1), scale=st.sampled_from([0.0, 0.1, 3.0, 1e3]),
       sigma=st.floats(0.01, 5.0), norm=st.sampled_from(["l2", "max"]), layout=st.sampled_from(nac.ACTORS))
def test_constraints_hold_for_samples_and_after_updates(seed, scale, sigma, norm, layout):
    aset = wfdcob(norm)
    reg = nac.regions(aset)
    sample, greedy, update = JITTED[norm]
    rng = np.random.default_rng(seed)
    W = nac.init_actor(aset.n_choices, 3, NET.size, layout)
    W = W + jnp.asarray(scale * rng.normal(size=W.shape), jnp.float32)
    stats = nac.lstd_init(NET.size + W.size)
    key = jax.random.PRNGKey(seed % 1000)
    for t in range(6):
        key, k1, k2 = jax.random.split(key, 3)
        i = int(jax.random.randint(k1, (), 0, aset.n_choices))
        phi = ngnet.features(NET, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32))
        z, u = sample(k2, W, reg, i, phi, sigma)
        assert inside(aset, reg, i, u, norm)
        assert inside(aset, reg, i, greedy(W, reg, i, phi), norm)
        phi2 = ngnet.features(NET, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32))
        f, fn = nac.nac_features(phi, phi2, nac.compatible_features(z, W, i, phi, sigma))
        stats = LSTD_STEP(stats, f, fn, float(rng.normal()))
        if t % 2 == 1:
            W, stats = update(W, stats)
            assert np.isfinite(np.asarray(W)).all()
            for j in range(aset.n_choices):  # every choice's mean action after the update
                assert inside(aset, reg, j, greedy(W, reg, j, phi), norm)


@pytest.mark.parametrize("layout", nac.ACTORS)
def test_initial_actor_is_eq16(layout):
    """W = 0: every mean action is WF-DCOB's eq. (16) initial wire."""
    aset = wfdcob()
    reg = nac.regions(aset)
    W = nac.init_actor(aset.n_choices, 3, NET.size, layout)
    phi = ngnet.features(NET, jnp.zeros(3, jnp.float32))
    U = np.stack([np.asarray(nac.greedy(W, reg, i, phi)) for i in range(aset.n_choices)])
    np.testing.assert_allclose(U, np.asarray(aset.init_params(None).U), rtol=1e-6)


# -- jit / vmap, schedule, options -----------------------------------------------------------------------------
def test_sample_and_features_vmap_over_learners():
    aset = wfdcob()
    reg = nac.regions(aset)
    rng = np.random.default_rng(7)
    B = 5
    W = jnp.asarray(rng.normal(size=(B, aset.n_choices, 3, 6)), jnp.float32)
    keys = jax.random.split(jax.random.PRNGKey(0), B)
    idx = jnp.asarray(rng.integers(0, aset.n_choices, B))
    phi = jax.vmap(lambda x: ngnet.features(NET, x))(jnp.asarray(rng.uniform(-1, 1, (B, 3)), jnp.float32))

    def one(k, Wb, i, p):
        z, u = nac.sample(k, Wb, reg, i, p, 0.3)
        return u, nac.compatible_features(z, Wb, i, p, 0.3)

    u, psi = jax.jit(jax.vmap(one))(keys, W, idx, phi)
    for b in range(B):
        ub, pb = one(keys[b], W[b], idx[b], phi[b])
        np.testing.assert_allclose(np.asarray(u[b]), np.asarray(ub), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(np.asarray(psi[b]), np.asarray(pb), rtol=1e-6, atol=1e-7)


def test_sigma_schedule():
    for n in (0, 10, 1000, 10**5):
        assert float(nac.sigma_schedule(0.5, 0.001, 0.01, n)) == pytest.approx(max(0.5 * math.exp(-0.001 * n), 0.01),
                                                                              rel=1e-6)


@pytest.mark.parametrize("kw, words", [({"sigma0": 0}, "method.sigma0 must be > 0"),
                                       ({"sigma_min": 1.0}, "method.sigma_min must be <="),
                                       ({"forget": 1.5}, "method.forget must be in [0, 1]"),
                                       ({"update_every": 0}, "method.update_every must be >= 1"),
                                       ({"ball_norm": "l1"}, "method.ball_norm must be"),
                                       ({"interval_ranges": [[0.5, 0.1]]}, "0 < start <= end"),
                                       ({"critic": "lsq"}, "method.critic must be"),
                                       ({"advantage_step": 0}, "method.advantage_step must be > 0")])
def test_bad_options_are_one_line_errors(kw, words):
    with pytest.raises(ConfigError) as e:
        nac.NACConfig(**kw)
    assert words in str(e.value) and "\n" not in str(e.value)


# -- one action at a time: the composition the training loop will run ------------------------------------------
HYPER = dict(lam=0.9, update_every=3, step=0.2, forget=0.5, ridge=1e-2)


def test_observe_is_lstd_steps_and_periodic_actor_updates():
    """``observe`` equals lstd_step per action and actor_update after every update_every-th action."""
    rng = np.random.default_rng(8)
    state = nac.init_state(4, 3, NET.size, "per_choice")
    W, stats = state.W, state.stats
    obs = jax.jit(lambda s, *a: nac.observe(s, *a, **HYPER))
    for t in range(7):
        phi, phi2 = (ngnet.features(NET, jnp.asarray(rng.uniform(-1, 1, 3), jnp.float32)) for _ in range(2))
        i, z, r, g = int(rng.integers(4)), jnp.asarray(rng.normal(size=3), jnp.float32), float(rng.normal()), 0.9
        state = obs(state, phi, i, z, 0.4, r, g, phi2)
        f, fn = nac.nac_features(phi, phi2, nac.compatible_features(z, W, i, phi, 0.4))
        stats = nac.lstd_step(stats, f, fn, r, g, HYPER["lam"])
        if (t + 1) % HYPER["update_every"] == 0:
            W, stats, _, _ = nac.actor_update(W, stats, HYPER["step"], HYPER["forget"], HYPER["ridge"])
        # float32 solves compiled vs eager differ in rounding only
        np.testing.assert_allclose(np.asarray(state.W), np.asarray(W), rtol=1e-3, atol=1e-4)
        assert int(state.count) == (t + 1) % HYPER["update_every"]
    assert np.abs(np.asarray(W)).max() > 0  # the updates did move the actor


def test_actor_learns_a_target_inside_the_ball():
    """A one-action task through the squash: reward −||q_trg − q*(x)||² − (g − g*)² with the optimum
    q*(x) inside the eq. 13 ball and g* inside I_R; the learned greedy action approaches it from
    eq. (16)'s start (the centre and the middle of the range)."""
    c, R, lo, hi = jnp.asarray([0.2, -0.1]), 0.3, 0.1, 0.5
    reg = nac.Regions(c[None], jnp.asarray([R]), jnp.asarray([lo]), jnp.asarray([hi]))

    def target(x):  # inside the region for x ∈ [-1, 1]
        return jnp.concatenate([jnp.asarray([0.4]), c + 0.6 * R * jnp.asarray([x, -x]) / jnp.sqrt(2.0)])

    def feats(x):
        return jnp.asarray([1.0, 0.0]) + x * jnp.asarray([0.0, 1.0])

    def step(carry, key):
        state = carry
        k1, k2 = jax.random.split(key)
        x = jax.random.uniform(k1, (), minval=-1.0, maxval=1.0)
        phi = feats(x)
        z, u = nac.sample(k2, state.W, reg, 0, phi, 0.3)
        r = -jnp.sum((u - target(x)) ** 2) / R**2
        return nac.observe(state, phi, 0, z, 0.3, r, 0.0, jnp.zeros(2), lam=0.0, update_every=20, step=0.3,
                           forget=0.0, ridge=1e-3), None

    xs = jnp.linspace(-1, 1, 9)

    def error(W):
        return float(jnp.mean(jax.vmap(lambda x: jnp.sum((nac.greedy(W, reg, 0, feats(x)) - target(x)) ** 2))(xs)))

    state = nac.init_state(1, 3, 2, "shared")
    before = error(state.W)
    state, _ = jax.jit(lambda s, k: jax.lax.scan(step, s, k))(state, jax.random.split(jax.random.PRNGKey(0), 4000))
    after = error(state.W)
    assert after < 0.1 * before, (before, after)  # a wrong-signed step ends ~10x above the start


# -- the incremental critic (critic=td: Bhatnagar et al. 2009, Algorithm 3) ---------------------------------------
TD_STEP = jax.jit(nac.td_step)


def test_incremental_critic_finds_the_bandit_natural_gradient():
    """The bandit above (γ = 0): w of w ← w + ξσ²(δ − ψ·w)ψ, with δ = r − v·φ and v learned by TD(0)
    alongside, approaches the closed form 2σ²(M − W) as the steps shrink (ξ_t, α_t ∝ 1/t: a
    Robbins-Monro regression of δ on ψ; E[ψφᵀ] = 0, so v's error does not bias w)."""
    sigma, n = 0.5, 40000
    rng = np.random.default_rng(11)
    W = rng.normal(size=(2, 3)) * 0.3
    M = rng.normal(size=(2, 3))
    phi, z, r = bandit(12, n, W, M, sigma)
    W1 = jnp.asarray(W, jnp.float32)  # a shared actor
    steps = 2.0 / (50.0 + np.arange(n)) * 50.0 / 6.0  # ~1/t after a burn-in, ξ_0σ²|ψ|² < 2

    def step(stats, row):
        p, zz, rr, a = row
        psi = nac.compatible_features(zz, W1, 0, p, sigma)
        return nac.td_step(stats, p, psi, rr, 0.0, jnp.zeros_like(p), 0.0, sigma, a, a), None

    stats, _ = jax.lax.scan(jax.jit(step), nac.td_init(3, 6),
                            tuple(jnp.asarray(a, jnp.float32) for a in (phi, z, r, steps)))
    np.testing.assert_allclose(np.asarray(stats.w).reshape(2, 3), 2 * sigma**2 * (M - W), atol=0.08)
    # v: the least-squares value E[r | x] projected on φ, by float64 numpy (r's mean given x is quadratic in x)
    v_ref = np.linalg.lstsq(phi, r, rcond=None)[0]
    np.testing.assert_allclose(np.asarray(stats.v), v_ref, atol=0.15)
    # the actor step uses w as it is (nothing forgotten) and lands near the optimum for step 1/(2σ²)
    W2, kept, _, w = nac.actor_update(W1, stats, 1 / (2 * sigma**2), 0.5, 0.0)
    assert kept is stats and w is stats.w
    np.testing.assert_allclose(np.asarray(W2), M, atol=0.2)


@pytest.mark.parametrize("lam", [0.0, 0.9])
def test_incremental_critic_learns_the_chain_values(lam):
    """The deterministic chain of the LSTD test, 400 episodes of TD(λ) with a small step: v → the numpy
    Bellman solution (tabular features: the TD(λ) fixed point for every λ)."""
    n, gamma = 5, 0.9
    r = np.array([0.1, -0.2, 0.3, 0.0, 1.0])
    V = np.linalg.solve(np.eye(n) - gamma * np.diag(np.ones(n - 1), 1), r)
    eye = jnp.eye(n, dtype=jnp.float32)
    psi = jnp.zeros((2,), jnp.float32)
    stats = nac.td_init(n, 2)
    for _ in range(400):
        for s in range(n):
            nxt = eye[s + 1] if s + 1 < n else jnp.zeros(n, jnp.float32)
            stats = TD_STEP(stats, eye[s], psi, float(r[s]), gamma if s + 1 < n else 0.0, nxt, lam, 1.0, 0.05, 0.0)
        stats = stats._replace(e=jnp.zeros_like(stats.e))  # an episode's start (semimdp.fresh_critic)
    np.testing.assert_allclose(np.asarray(stats.v), V, atol=1e-3)


def test_incremental_step_matches_a_float64_hand_step():
    """One step, every quantity by hand in float64: δ, the trace, v, the σ²-scaled w step, γλ e."""
    rng = np.random.default_rng(13)
    e, v, w = rng.normal(size=4), rng.normal(size=4), rng.normal(size=6)
    phi, phi2, psi = rng.uniform(size=4), rng.uniform(size=4), rng.normal(size=6)
    r, g, lam, sig, a, xi = 0.7, 0.9, 0.8, 0.3, 0.05, 0.2
    out = nac.td_step(nac.TDStats(*(jnp.asarray(x, jnp.float32) for x in (e, v, w))), jnp.asarray(phi, jnp.float32),
                      jnp.asarray(psi.reshape(2, 3), jnp.float32), r, g, jnp.asarray(phi2, jnp.float32), lam, sig, a, xi)
    delta = r + g * v @ phi2 - v @ phi
    e1 = e + phi
    np.testing.assert_allclose(np.asarray(out.v), v + a * delta * e1, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.w), w + xi * sig**2 * (delta - psi @ w) * psi, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.e), g * lam * e1, rtol=1e-5, atol=1e-6)
