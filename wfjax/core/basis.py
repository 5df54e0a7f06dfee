"""Basis-function generation for the humanoid (paper §VI-A): the BFs are made before learning so
that the NGnet can represent the robot's dynamics.

* :func:`collect_states`: states visited by random DCOB-style motions (cubic trajectories, eqs.
  9-10, to random joint-angle targets with random interval factors, followed by the task's PD).
* :func:`fit_em`: EM fitting of a Gaussian mixture (the NGnet's units) in JAX on those states, in a
  chosen subspace of the state (the joint angles by default, like the reference sets).
* :func:`space_filling`: a deterministic space-filling set over the joint-angle box (Halton points
  relaxed by Lloyd iterations).
* :func:`bubbles`: repulsion-packed centres in the joint-angle box, the construction of the
  reference's 300-unit "bubble" set (its spacing and σ).

Both embed the fitted subspace into the full state with μ = 0 and Σ⁻¹ = 1e-6 on the other
dimensions (as the reference files do), so those dimensions cancel in eq. (7).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import trajectory
from .batching import auto_cap, microbatched
from .ngnet import NGnet, from_precisions

UNUSED_PRECISION = 1e-6


def embed(mu_sub: np.ndarray, prec_sub: np.ndarray, dims, full_dim: int) -> NGnet:
    """Place units living on state dimensions ``dims`` into the full state space."""
    k = mu_sub.shape[0]
    mu = np.zeros((k, full_dim))
    prec = np.tile(np.eye(full_dim) * UNUSED_PRECISION, (k, 1, 1))
    idx = np.asarray(dims)
    mu[:, idx] = mu_sub
    prec[:, idx[:, None], idx[None, :]] = prec_sub
    return from_precisions(mu, prec)


def halton(n: int, d: int, skip: int = 20) -> np.ndarray:
    """The first ``n`` points (after ``skip``) of the d-dimensional Halton sequence in [0, 1)^d."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37][:d]
    out = np.zeros((n, d))
    for j, b in enumerate(primes):
        for i in range(n):
            f, r, x = 1.0, 0.0, i + skip + 1
            while x > 0:
                f /= b
                r += f * (x % b)
                x //= b
            out[i, j] = r
    return out


def space_filling(n_units: int, low, high, dims, full_dim: int, lloyd_iters: int = 30,
                  sigma_ratio: float = 0.306) -> NGnet:
    """Deterministic space-filling units over the box [low, high] (on ``dims``).

    Centres: Halton points in the box, spread by ``lloyd_iters`` Lloyd (k-means) iterations on a
    dense Halton sample. Isotropic σ = ``sigma_ratio`` × the median nearest-centre distance (the
    reference's bubble set has σ ≈ 0.306 × its nearest-neighbour spacing).
    """
    if n_units < 2:
        raise ValueError(f"a space-filling set needs at least 2 units (σ comes from their spacing), got {n_units}")
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    d = low.shape[0]
    centres = low + (high - low) * halton(n_units, d)
    sample = low + (high - low) * halton(max(40 * n_units, 4000), d, skip=1000)
    for _ in range(lloyd_iters):
        lab = np.argmin(((sample[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
        for k in range(n_units):
            pts = sample[lab == k]
            if len(pts):
                centres[k] = pts.mean(0)
    dist = np.sqrt(((centres[:, None] - centres[None]) ** 2).sum(-1))
    np.fill_diagonal(dist, np.inf)
    sigma = sigma_ratio * float(np.median(dist.min(1)))
    prec = np.tile(np.eye(d) / sigma**2, (n_units, 1, 1))
    return embed(centres, prec, dims, full_dim)


def bubbles(n_units: int, low, high, dims, full_dim: int, margin: float = 0.1, iters: int = 400,
            sigma_ratio: float = 0.3, seed: int = 0) -> NGnet:
    """A "bubble" set like the reference's ``ngnet_bq01`` (docs/humanoid.md#basis-functions): centres pushed
    apart by short-range repulsion until they pack the box [low + margin, high − margin] uniformly
    (a max–min spacing), isotropic σ = ``sigma_ratio`` × the median nearest-centre distance (the
    reference: σ = 0.6 × bubble radius = 0.3 × spacing). Deterministic for a given ``seed``.

    Each iteration moves every centre along Σ_j (d_ij⁻⁸ normalised) (c_i − c_j)/d_ij over its
    neighbours, with a step that shrinks from 0.1 to 0.01 of the spacing, and clips it into the box."""
    rng = np.random.default_rng(seed)
    lo = np.asarray(low, np.float64) + margin
    hi = np.asarray(high, np.float64) - margin
    d = lo.shape[0]
    c = lo + (hi - lo) * rng.random((n_units, d))
    spacing = (np.prod(hi - lo) / n_units) ** (1.0 / d)
    for it in range(iters):
        diff = c[:, None, :] - c[None]
        dist = np.sqrt((diff**2).sum(-1))
        np.fill_diagonal(dist, np.inf)
        w = (spacing / dist) ** 8
        force = (w[..., None] * diff / dist[..., None]).sum(1)
        force /= np.linalg.norm(force, axis=1, keepdims=True) + 1e-12
        step = spacing * (0.1 + (0.01 - 0.1) * it / max(1, iters - 1))
        c = np.clip(c + step * force, lo, hi)
    dist = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
    np.fill_diagonal(dist, np.inf)
    sigma = sigma_ratio * float(np.median(dist.min(1)))
    return embed(c, np.tile(np.eye(d) / sigma**2, (n_units, 1, 1)), dims, full_dim)


def motion_policy(env, intervals=(0.075, 0.1, 0.2), low=None, high=None):
    """Random DCOB-style motions as a pure policy: ``(start, step)`` with ``start(state, key) ->
    motion`` and ``step((state, motion), key) -> ((state, motion), (x, done))`` (one control step;
    the episode restarts when it ends). Used for basis generation and as the benchmarks' raw-env
    workload (a robot that moves and falls like an exploring learner).

    A motion: a random target q in the box [low, high] of C_p (default [-1, 1]), an interval factor
    g from ``intervals``, the cubic of eqs. (9)-(10) with T_f = g·max|Δq| (eqs. 11-12), followed to
    its end.
    """
    q_dim = env.q_dim
    lo = jnp.asarray(-np.ones(q_dim) if low is None else low, jnp.float32)
    hi = jnp.asarray(np.ones(q_dim) if high is None else high, jnp.float32)
    g_set = jnp.asarray(intervals, jnp.float32)
    dt = env.control_dt

    def start(state, k):
        k1, k2 = jax.random.split(k)
        q0 = env.cp(env.observe(state))
        qf = jax.random.uniform(k1, (q_dim,), minval=lo, maxval=hi)
        g = g_set[jax.random.randint(k2, (), 0, g_set.shape[0])]
        return q0, qf, g * trajectory.interval_unit(qf, q0), jnp.int32(0)

    def step(carry, k):
        state, (q0, qf, T, j) = carry
        k_reset, k_motion = jax.random.split(k)
        t = (j + 1).astype(jnp.float32) * dt
        q_des = trajectory.cubic(q0, qf, jnp.zeros_like(qf), jnp.zeros_like(qf), T, t)
        state, _, done, x = env.step(state, q_des)
        fresh = env.reset(k_reset)
        state = jax.tree.map(lambda a, b: jnp.where(done, a, b), fresh, state)
        ended = (t >= T) | done
        motion = jax.tree.map(lambda a, b: jnp.where(ended, a, b), start(state, k_motion), (q0, qf, T, j + 1))
        return (state, motion), (x, done)

    return start, step


def random_motions(env, key, robots: int = 16, control_steps: int = 4000, intervals=(0.075, 0.1, 0.2),
                   low=None, high=None):
    """``robots`` robots doing random DCOB-style motions (:func:`motion_policy`) for
    ``control_steps`` control steps each. Returns numpy (xs, dones), both (robots, control_steps,
    ...): the observation after every control step and whether the episode ended at it (the next
    observation then belongs to a fresh episode)."""
    start, step = motion_policy(env, intervals, low, high)

    def one_robot(k):
        k0, k1, ks = jax.random.split(k, 3)
        state = env.reset(k0)
        return jax.lax.scan(step, (state, start(state, k1)), jax.random.split(ks, control_steps))[1]

    xs, dones = jax.jit(microbatched(jax.vmap(one_robot), auto_cap(env)))(jax.random.split(key, robots))
    return np.asarray(xs, np.float64), np.asarray(dones)


def collect_states(env, key, robots: int = 16, control_steps: int = 4000, every: int = 4,
                   intervals=(0.075, 0.1, 0.2), low=None, high=None) -> np.ndarray:
    """States x visited by :func:`random_motions` (one state kept every ``every`` control steps),
    the non-finite ones dropped: (N, obs_dim)."""
    xs, _ = random_motions(env, key, robots, control_steps, intervals, low, high)
    xs = xs[:, ::every].reshape(-1, env.obs_dim)
    return xs[np.all(np.isfinite(xs), axis=1)]


def transitions(xs: np.ndarray, dones: np.ndarray, horizon: int):
    """Pairs (x_t, x_{t+h}) of :func:`random_motions` output that stay inside one episode (and are
    finite): two (N, obs_dim) arrays."""
    T = xs.shape[1] - horizon
    ended = np.stack([dones[:, k:k + T] for k in range(horizon)]).any(0)  # an episode end in [t, t+h)
    x0, x1 = xs[:, :T][~ended], xs[:, horizon:][~ended]
    ok = np.all(np.isfinite(x0), axis=1) & np.all(np.isfinite(x1), axis=1)
    return x0[ok], x1[ok]


def fit_em(data: np.ndarray, n_units: int, key, dims, full_dim: int, iters: int = 100,
           reg: float = 1e-3, diagonal: bool = False) -> tuple[NGnet, dict]:
    """EM for a Gaussian mixture with ``n_units`` units on ``data[:, dims]`` (JAX, float32).

    Initialised from ``n_units`` distinct data points chosen with ``key``; ``reg`` is added to the
    covariance diagonal (keeps units from collapsing). Returns the embedded NGnet and a log
    (log-likelihood per iteration, final mixing weights)."""
    x = jnp.asarray(data[:, np.asarray(dims)], jnp.float32)
    n, d = x.shape
    if n < n_units:
        raise ValueError(f"EM needs at least {n_units} states, got {n}")
    mu = x[jax.random.choice(key, n, (n_units,), replace=False)]
    var0 = jnp.var(x, axis=0)
    cov = jnp.tile(jnp.diag(var0 / n_units ** (2.0 / d)), (n_units, 1, 1))
    logw = jnp.full(n_units, -jnp.log(n_units))
    eye = jnp.eye(d)

    def estep(mu, cov, logw):
        prec = jnp.linalg.inv(cov)
        diff = x[:, None, :] - mu[None]
        maha = jnp.einsum("nki,kij,nkj->nk", diff, prec, diff)
        logdet = jnp.linalg.slogdet(cov)[1]
        logp = logw - 0.5 * (maha + logdet + d * jnp.log(2 * jnp.pi))
        ll = jax.scipy.special.logsumexp(logp, axis=1)
        return jnp.exp(logp - ll[:, None]), ll.mean()

    @jax.jit
    def em_step(carry, _):
        mu, cov, logw = carry
        r, ll = estep(mu, cov, logw)
        nk = r.sum(0) + 1e-9
        mu = (r.T @ x) / nk[:, None]
        diff = x[:, None, :] - mu[None]
        cov = jnp.einsum("nk,nki,nkj->kij", r, diff, diff) / nk[:, None, None] + reg * eye
        if diagonal:
            cov = cov * eye
        return (mu, cov, jnp.log(nk / n)), ll

    (mu, cov, logw), lls = jax.lax.scan(em_step, (mu, cov, logw), None, length=iters)
    prec = np.linalg.inv(np.asarray(cov, np.float64))
    net = embed(np.asarray(mu, np.float64), prec, dims, full_dim)
    return net, {"log_likelihood": np.asarray(lls).tolist(), "weights": np.exp(np.asarray(logw)).tolist()}
