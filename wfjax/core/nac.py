"""Natural actor-critic over the DCOB action space (the paper's §VIII future work): the pure pieces.

Design (the choices and why)
----------------------------
* **Hybrid action.** An action is a choice i = k·|I_R| + r (BF k, interval range r, the WF-DCOB wire
  index of §III-C) and a continuous refinement u = (g, q_trg) of that choice. The choice i stays
  discrete, picked by DCOB's Boltzmann rule (eq. 18) over linear values θ_i·φ(x) learned by Peng's
  Q(λ) as now; the actor refines (g, q_trg) of the chosen i. Why: §VI-C finds the discrete DCOB set
  "enough fine", and the failure §VIII blames is wire-fitting's nonlinear *value* of a continuous
  action; a Gaussian over all of Q-space would lose the BF-directed structure that makes DCOB work
  (every run reaches the goal), whereas a local refinement per choice keeps it and asks exactly
  §VIII's question: does a stable continuous learner improve on the fixed centres?
* **Policy.** Given i, an unconstrained z ∈ R^(1+Q) is drawn from N(m_i(x), σ² I) with the mean
  linear in the NGnet features (eq. 7): m_i(x) = W_i φ(x), W_i ∈ R^((1+Q)×K). The executed action is
  u = S_i(z), a smooth bijection onto the constraint set of wire i (§III-C):

      g     = (g_s + g_e)/2 + (g_e − g_s)/2 · tanh(z_0)                 (g ∈ I_R range r)
      q_trg = c_k + R_k · z_q / sqrt(1 + ||z_q||²)      (l2 ball of eq. 13, R_k = F_n d_n^Q(k))
      q_trg = c_k + R_k · tanh(z_q)                      (max-norm ball: the cube)

  with c_k = C_p(μ_k). S_i(0) is WF-DCOB's eq. (16) initial wire (centre of BF k, middle of the
  range), so W = 0 initialises the actor exactly as WF-DCOB initialises its wires.
  Squashing rather than projection: a projected (clipped) Gaussian puts probability mass on the
  boundary, where log π has no density and ∇_θ log π is wrong; with a bijection, the density of u is
  π_z(z)·|det ∂S/∂z|⁻¹ and the Jacobian does not depend on the actor parameters, so ∇_θ log π(u|x) =
  ∇_θ log N(z; m_i(x), σ²I): log π and the compatible features are computed of the unconstrained
  sample, and every action lies inside the constraints for every W (no projection after an update).
* **Actor layout** (``actor``): ``per_choice`` gives every choice its own W_i (the analogue of
  WF-DCOB's one U_i per wire); ``shared`` (default) one W for all choices, its mean read in the
  unconstrained units of whichever region is chosen (a state-dependent refinement "g longer, target
  further along z_q" relative to the chosen BF). The LSTD matrix below has the side K + |W| where |W|
  is the actor's size: shared, K + (1+Q)K (maze 256, humanoid with 300 BFs 2100); per choice it
  is K + n_choices(1+Q)K (maze 12352), beyond what a dense LSTD per learner can hold.
* **Compatible features** (Sutton et al. 2000; Peters & Schaal 2008, eq. 9): ψ(x, i, z) =
  ∇_W log π = block i: ((z − W_i φ(x))/σ²) ⊗ φ(x), zero in the other blocks. The discrete choice's
  own log-probability does not enter: it depends on the Q(λ) values, not on W.
* **Critic and natural gradient: NAC-LSTD** (Peters & Schaal 2008, "Natural Actor-Critic",
  Neurocomputing 71:1180-1190, Table 1 "Natural Actor-Critic Algorithm with LSTD-Q(λ)"): one
  LSTD-Q(λ) over the features φ̂_t = [φ(x_t); ψ_t], φ̃_t = [φ(x_{t+1}); 0]; the solution
  [v; w] = A⁻¹ b gives the value weights v (V(x) = v·φ(x), linear in φ) and the advantage weights w,
  which are the natural gradient F⁻¹∇J (compatible function approximation). Chosen over episodic
  NAC because it learns from each action's transition (x, a, r, x', γ) — the semi-MDP data the other
  methods use, with γ applied once per action — needs no episode-long returns (crawl and jump
  episodes are long, and the maze's terminal reward would be the only signal of an episodic
  regression), and its statistics have a fixed size that fits one compiled loop.
  The trace decays by γλ per action (Boyan 2002's LSTD(λ); Table 1's λ stands for our γλ) and is
  cut at terminal transitions (γ = 0 there). Table 1 updates θ when the angle between successive w
  falls below ε; here the caller updates every ``update_every`` actions (a fixed schedule keeps the
  compiled loop's shape), then forgets the statistics by β (Table 1's forgetting factor).
* **Incremental critic** (``critic=td``; Bhatnagar, Sutton, Ghavamzadeh & Lee 2009, "Natural
  actor-critic algorithms", Automatica 45:2471-2482, Algorithm 3): the same value weights v and
  compatible weights w in O(K + |W|) memory and time per action instead of the LSTD matrix's
  O((K + |W|)²) (the humanoid's 2100² = 17.6 MB per learner). With δ = r + γ v·φ(x') − v·φ(x):
  v ← v + α_v δ e (TD(λ), trace e ← γλ e + φ), and w ← w + ξ σ² (δ − ψ·w) ψ, the stochastic
  least-squares regression of δ on ψ whose fixed point is Algorithm 3's (for the discounted
  problem). The step ξ is scaled by σ² (the sample's): E[σ²ψψᵀ] = I ⊗ E[φφᵀ] does not depend on σ,
  so one ξ stays stable as σ decays (ψ grows as 1/σ); for a fixed σ the fixed point is unchanged.
  Algorithm 3 moves θ by β w at every step; here, as with LSTD, every ``update_every`` actions,
  and w is kept (not forgotten) across actor steps.
* **Exploration**: σ = max(σ0·exp(−σ_decay·N_eps), σ_min), per episode like the temperature of
  §IV-B; greedy evaluation uses the mean action S_i(W_i φ(x)).

:func:`observe` is one finished action of the semi-MDP on a :class:`NACState`. The training loop
(``method=nac``: :class:`wfjax.core.action_sets.NAC`, :mod:`wfjax.train.semimdp`) runs the same steps
split in two: :func:`refine` at the choice (its :class:`Sample` stored with the choice), :func:`accumulate`
at the action's update (ψ of the stored sample, :func:`sample_features`), and :func:`actor_update` for the
learners whose ``update_every``-th action it was, at the level of the batch (docs/nac.md).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .schema import NACConfig  # noqa: F401  (the options, with the other methods' in schema)


def sigma_schedule(sigma0, sigma_decay, sigma_min, episode):
    """σ = max(σ0·exp(−σ_decay·N_eps), σ_min), the exploration noise of episode N_eps."""
    return jnp.maximum(sigma0 * jnp.exp(-sigma_decay * jnp.asarray(episode, jnp.float32)), sigma_min)


# -- the constraint regions of the choices (WF-DCOB's wires, §III-C) ---------------------------------
class Regions(NamedTuple):
    """Per choice i = k·|I_R| + r: ball centre C_p(μ_k) (W, Q), radius F_n·d_n^Q(k) (W,), and the
    interval range [g_s, g_e] (W,), (W,)."""

    centre: jax.Array
    radius: jax.Array
    g_lo: jax.Array
    g_hi: jax.Array


def regions(aset) -> Regions:
    """The regions of a :class:`wfjax.core.action_sets.WFDCOB` action set: the same centres, d_n of
    eq. (15), F_n and interval ranges that its ``project`` enforces (wire i ↔ choice i)."""
    n_ranges = len(aset.interval_ranges)
    bf = np.repeat(np.arange(aset.net.size), n_ranges)
    r = np.tile(np.asarray(aset.interval_ranges, np.float32), (aset.net.size, 1))
    return Regions(centre=jnp.asarray(np.asarray(aset.centres_q)[bf]),
                   radius=jnp.asarray(aset.Fn * np.asarray(aset.dn)[bf], jnp.float32),
                   g_lo=jnp.asarray(r[:, 0]), g_hi=jnp.asarray(r[:, 1]))


def squash(z, centre, radius, g_lo, g_hi, ball_norm: str = "l2"):
    """u = S(z) = (g, q_trg): the smooth bijection of R^(1+Q) onto the open constraint set of one
    choice (module docstring); S(0) = eq. (16)'s initial wire."""
    # the clip is a no-op in exact arithmetic; it keeps float32 rounding (0.25 − 0.05 < 0.2) inside I_R
    g = jnp.clip(0.5 * (g_lo + g_hi) + 0.5 * (g_hi - g_lo) * jnp.tanh(z[0]), g_lo, g_hi)
    zq = z[1:]
    if ball_norm == "max":
        q = centre + radius * jnp.tanh(zq)
    elif ball_norm == "l2":
        q = centre + radius * zq / jnp.sqrt(1.0 + jnp.sum(zq * zq))
    else:
        raise ValueError(f"ball_norm must be l2 or max, got {ball_norm!r}")
    return jnp.concatenate([g[None], q])


def squash_choice(z, reg: Regions, i, ball_norm: str = "l2"):
    """:func:`squash` into the region of choice i."""
    return squash(z, reg.centre[i], reg.radius[i], reg.g_lo[i], reg.g_hi[i], ball_norm)


# -- the Gaussian actor --------------------------------------------------------------------------------
ACTORS = ("per_choice", "shared")


def init_actor(n_choices: int, action_dim: int, n_features: int, layout: str = "per_choice"):
    """W = 0: every mean is S_i(0), WF-DCOB's eq. (16) initialisation. ``per_choice``: W of shape
    (n_choices, 1+Q, K), one mean per choice; ``shared``: (1+Q, K), one mean W φ(x) in the
    unconstrained units of whichever region is chosen (the layout is read off W's rank)."""
    if layout not in ACTORS:
        raise ValueError(f"actor layout must be per_choice or shared, got {layout!r}")
    shape = (n_choices, action_dim, n_features) if layout == "per_choice" else (action_dim, n_features)
    return jnp.zeros(shape, jnp.float32)


def mean(W, i, phi):
    """m_i(x) = W_i φ(x) (per-choice W) or W φ(x) (shared W), the unconstrained mean of choice i."""
    return (W[i] if W.ndim == 3 else W) @ phi


def log_prob(z, W, i, phi, sigma):
    """log N(z; W_i φ(x), σ² I) of the unconstrained sample (the θ-dependent part of log π(u|x, i))."""
    d = z - mean(W, i, phi)
    n = z.shape[-1]
    return -0.5 * jnp.sum(d * d) / sigma**2 - n * jnp.log(sigma) - 0.5 * n * jnp.log(2.0 * jnp.pi)


def compatible_features(z, W, i, phi, sigma):
    """ψ = ∇_W log π (shape of W): ((z − m_i(x))/σ²) ⊗ φ(x), in block i for a per-choice W."""
    block = jnp.outer((z - mean(W, i, phi)) / sigma**2, phi)
    return jnp.zeros_like(W).at[i].set(block) if W.ndim == 3 else block


def sample(key, W, reg: Regions, i, phi, sigma, ball_norm: str = "l2"):
    """Explore: z ~ N(W_i φ(x), σ² I), u = S_i(z); returns (z, u)."""
    m = mean(W, i, phi)
    z = m + sigma * jax.random.normal(key, m.shape, m.dtype)
    return z, squash_choice(z, reg, i, ball_norm)


def greedy(W, reg: Regions, i, phi, ball_norm: str = "l2"):
    """The evaluation action: the mean mapped into the region, S_i(W_i φ(x))."""
    return squash_choice(mean(W, i, phi), reg, i, ball_norm)


# -- NAC-LSTD (Peters & Schaal 2008, Table 1) -------------------------------------------------------------
class LSTDStats(NamedTuple):
    """LSTD-Q(λ) statistics over [φ; ψ]: the trace e (n,), A (n, n), b (n,)."""

    e: jax.Array
    A: jax.Array
    b: jax.Array


def lstd_init(n: int) -> LSTDStats:
    return LSTDStats(jnp.zeros((n,), jnp.float32), jnp.zeros((n, n), jnp.float32), jnp.zeros((n,), jnp.float32))


def lstd_step(stats: LSTDStats, feat, feat_next, reward, discount, lam) -> LSTDStats:
    """One transition (one action of the semi-MDP): feat = φ̂_t = [φ(x_t); ψ_t], feat_next = φ̃_t =
    [φ(x_{t+1}); 0], reward r_t, discount γ (0 at a terminal state).

        e ← e + φ̂_t;  A ← A + e (φ̂_t − γ φ̃_t)ᵀ;  b ← b + e r_t;  then e ← γλ e (the next action).
    """
    e = stats.e + feat
    A = stats.A + jnp.outer(e, feat - discount * feat_next)
    b = stats.b + e * reward
    return LSTDStats(discount * lam * e, A, b)


def lstd_solve(stats: LSTDStats, ridge: float = 0.0):
    """The LSTD fixed point (A + ridge·I)⁻¹ b."""
    n = stats.b.shape[0]
    return jnp.linalg.solve(stats.A + ridge * jnp.eye(n, dtype=stats.A.dtype), stats.b)


def nac_features(phi, phi_next, psi):
    """(φ̂_t, φ̃_t) of Table 1 from φ(x_t), φ(x_{t+1}) and ψ_t (any shape; flattened)."""
    psi = jnp.ravel(psi)
    return jnp.concatenate([phi, psi]), jnp.concatenate([phi_next, jnp.zeros_like(psi)])


def natural_gradient(stats: LSTDStats, n_value: int, ridge: float = 0.0):
    """(v, w): the critic's value weights (V(x) = v·φ(x)) and the compatible weights w = F⁻¹∇J."""
    sol = lstd_solve(stats, ridge)
    return sol[:n_value], sol[n_value:]


# -- the incremental natural actor-critic (Bhatnagar et al. 2009, Algorithm 3) ------------------------------
CRITICS = ("lstd", "td")


class TDStats(NamedTuple):
    """The incremental critic (``critic=td``): the value trace e (K,), the value weights v (K,) and the
    compatible weights w (|W|,)."""

    e: jax.Array
    v: jax.Array
    w: jax.Array


def td_init(n_value: int, actor_size: int) -> TDStats:
    z = lambda n: jnp.zeros((n,), jnp.float32)
    return TDStats(z(n_value), z(n_value), z(actor_size))


def td_step(stats: TDStats, phi, psi, reward, discount, phi_next, lam, sigma, critic_step, advantage_step) -> TDStats:
    """One action (module docstring, *Incremental critic*): δ = r + γ v·φ' − v·φ;
    e ← e + φ;  v ← v + α_v δ e;  w ← w + ξ σ² (δ − ψ·w) ψ;  then e ← γλ e (the next action)."""
    psi = jnp.ravel(psi)
    delta = reward + discount * stats.v @ phi_next - stats.v @ phi
    e = stats.e + phi
    v = stats.v + critic_step * delta * e
    w = stats.w + advantage_step * sigma**2 * (delta - psi @ stats.w) * psi
    return TDStats(discount * lam * e, v, w)


def init_stats(kind: str, n_value: int, actor_size: int):
    """Empty statistics of critic ``kind`` (:data:`CRITICS`)."""
    if kind not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {kind!r}")
    return lstd_init(n_value + actor_size) if kind == "lstd" else td_init(n_value, actor_size)


def actor_update(W, stats, step, forget, ridge):
    """Table 1's actor step: W ← W + step·w, then the statistics are forgotten by β = ``forget``
    (LSTD); with the incremental critic (:class:`TDStats`) w is its running estimate, kept as it is.
    Returns (W', stats', v, w)."""
    if isinstance(stats, TDStats):
        return W + step * stats.w.reshape(W.shape), stats, stats.v, stats.w
    n_value = stats.b.shape[0] - W.size
    v, w = natural_gradient(stats, n_value, ridge)
    W = W + step * w.reshape(W.shape)
    return W, LSTDStats(forget * stats.e, forget * stats.A, forget * stats.b), v, w


# -- one action of the semi-MDP on a NACState ----------------------------------------------------------------
class NACState(NamedTuple):
    """The actor W, its LSTD statistics and the number of actions since the last actor update."""

    W: jax.Array
    stats: LSTDStats
    count: jax.Array


def init_state(n_choices: int, action_dim: int, n_features: int, layout: str = "shared") -> NACState:
    W = init_actor(n_choices, action_dim, n_features, layout)
    return NACState(W, lstd_init(n_features + W.size), jnp.int32(0))


def observe(state: NACState, phi, i, z, sigma, reward, discount, phi_next, *, lam, update_every: int, step,
            forget, ridge) -> NACState:
    """One finished action (x, i, z) → (r, x', γ): accumulate LSTD-Q(λ) (γ once per action, 0 at a
    terminal state) and, every ``update_every`` actions, take the natural-gradient step."""
    psi = compatible_features(z, state.W, i, phi, sigma)
    stats = accumulate(state.stats, phi, psi, reward, discount, phi_next, lam)
    count = state.count + 1

    def update(args):
        W, st = args
        W, st, _, _ = actor_update(W, st, step, forget, ridge)
        return W, st

    W, stats = jax.lax.cond(count >= update_every, update, lambda a: a, (state.W, stats))
    return NACState(W, stats, jnp.where(count >= update_every, 0, count))


def accumulate(stats, phi, psi, reward, discount, phi_next, lam, sigma=1.0, critic_step=0.0, advantage_step=0.0):
    """The critic's step of one action: :func:`lstd_step` over Table 1's features [φ(x); ψ] and
    [φ(x'); 0], or :func:`td_step` (σ of the sample and the two step sizes) for :class:`TDStats`."""
    if isinstance(stats, TDStats):
        return td_step(stats, phi, psi, reward, discount, phi_next, lam, sigma, critic_step, advantage_step)
    feat, feat_next = nac_features(phi, phi_next, psi)
    return lstd_step(stats, feat, feat_next, reward, discount, lam)


# -- the pieces the training loop carries (method=nac) -----------------------------------------------------------
class Params(NamedTuple):
    """The parameters of ``method=nac``: the choice values' weights θ (n_choices, K), learned by Peng's
    Q(λ) as DCOB's, and the actor's mean weights W (:func:`init_actor`), learned by :func:`actor_update`
    (the choice values do not depend on W: ∇_W Q = 0)."""

    theta: jax.Array
    W: jax.Array


class Sample(NamedTuple):
    """The refinement drawn at a choice and stored with it: z, its mean m_i(x) under the W of the
    choice and σ; its compatible features follow from these alone (:func:`sample_features`)."""

    z: jax.Array
    mean: jax.Array
    sigma: jax.Array


class Hyper(NamedTuple):
    """A learner's sweepable NAC values (float32 scalars; ``NACConfig`` fields with ``sweep=True``)."""

    sigma0: jax.Array
    sigma_decay: jax.Array
    sigma_min: jax.Array
    actor_step: jax.Array


HYPER = Hyper._fields


class Critic(NamedTuple):
    """What a ``method=nac`` learner carries besides its parameters: the critic's statistics
    (:class:`LSTDStats` or :class:`TDStats`), the actions accumulated since the last actor update
    and its :class:`Hyper`."""

    stats: LSTDStats | TDStats
    count: jax.Array
    hyper: Hyper


def init_critic(n_value: int, actor_size: int, hyper: Hyper, kind: str = "lstd") -> Critic:
    return Critic(init_stats(kind, n_value, actor_size), jnp.int32(0), Hyper(*(jnp.float32(v) for v in hyper)))


def refine(key, W, reg: Regions, i, phi, sigma=None, ball_norm: str = "l2"):
    """The refinement of choice i at φ(x): (its :class:`Sample`, u = S_i(z)); z ~ N(W_i φ(x), σ² I)
    (:func:`sample`), or the mean (:func:`greedy`) where ``sigma`` is None (σ is then stored as 1)."""
    m = mean(W, i, phi)
    if sigma is None:
        return Sample(m, m, jnp.ones((), m.dtype)), squash_choice(m, reg, i, ball_norm)
    sigma = jnp.asarray(sigma, m.dtype)
    z, u = sample(key, W, reg, i, phi, sigma, ball_norm)
    return Sample(z, m, sigma), u


def sample_features(s: Sample, W, i, phi):
    """ψ = ∇_W log π at the stored sample (:func:`compatible_features` with the mean of the choice):
    ((z − m)/σ²) ⊗ φ(x), in block i of a per-choice W."""
    block = jnp.outer((s.z - s.mean) / s.sigma**2, phi)
    return jnp.zeros_like(W).at[i].set(block) if W.ndim == 3 else block
