"""Normalized Gaussian network (NGnet) features, paper eq. (7), and the nearest-BF distances of
eqs. (14)-(15).

An :class:`NGnet` holds the centres ``mu`` (K, D), the precisions ``prec`` = Σ⁻¹ (K, D, D) and
``half_logdet`` = ½ log det Σ⁻¹ (K,). The feature vector is

    φ_k(x) = G(x; μ_k, Σ_k) / Σ_k' G(x; μ_k', Σ_k')                                       (7)

computed with a log-sum-exp; each unit keeps its √det Σ⁻¹ factor (the (2π)^(-D/2) cancels).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class NGnet(NamedTuple):
    """Basis-function set: centres, precisions (Σ⁻¹) and ½·log det Σ⁻¹ of every unit."""

    mu: jax.Array  # (K, D)
    prec: jax.Array  # (K, D, D)
    half_logdet: jax.Array  # (K,)

    @property
    def size(self) -> int:
        return int(self.mu.shape[0])

    @property
    def dim(self) -> int:
        return int(self.mu.shape[1])

    @property
    def covariance(self) -> np.ndarray:
        return np.linalg.inv(np.asarray(self.prec, np.float64))


F32 = np.finfo(np.float32)
FLOAT32_RANGE = f"0, or {float(F32.tiny):.2g} to {float(F32.max):.2g} in magnitude"


def float32_problem(a: np.ndarray, tiny: bool = True) -> float | None:
    """The first value of ``a`` that float32 does not hold: beyond its largest (inf in training),
    or with ``tiny`` a non-zero magnitude below its smallest normal number (0 or a subnormal that
    has lost its digits: a precision of 1e-44 is a unit ~1e22 wide); else None."""
    mag = np.abs(np.asarray(a, np.float64))
    bad = (mag > float(F32.max)) | (tiny & (mag > 0) & (mag < float(F32.tiny)))
    return float(np.asarray(a, np.float64)[bad][0]) if bad.any() else None


def unit_problem(mu, prec) -> tuple[int, str] | None:
    """(unit, reason) of the first unit that is not a Gaussian: a non-finite centre or inverse
    covariance, a value float32 (the training's precision) cannot hold (:func:`float32_problem`), or
    an inverse covariance (symmetrised) that is not positive definite; None if all are."""
    mu, prec = np.asarray(mu, np.float64), np.asarray(prec, np.float64)
    for k in range(mu.shape[0]):
        if not np.isfinite(mu[k]).all():
            return k, "centre mu has a non-finite value (NaN or inf)"
        if not np.isfinite(prec[k]).all():
            return k, "inverse covariance has a non-finite value (NaN or inf)"
        for what, a, tiny in (("centre mu", mu[k], False), ("inverse covariance", prec[k], False),
                              ("inverse covariance's diagonal", np.diag(prec[k]), True)):
            bad = float32_problem(a, tiny)
            if bad is not None:
                return k, f"{what} has the value {bad:g}, which float32 cannot hold ({FLOAT32_RANGE})"
        low = float(np.linalg.eigvalsh(0.5 * (prec[k] + prec[k].T)).min())
        if not low > 0:
            return k, f"inverse covariance is not positive definite (smallest eigenvalue {low:.6g})"
    return None


def from_precisions(mu, prec, dtype=jnp.float32) -> NGnet:
    """Build an NGnet from centres (K, D) and inverse covariances (K, D, D) (symmetrised); a unit
    that is not a Gaussian (:func:`unit_problem`) is a one-line ValueError naming it."""
    mu = np.asarray(mu, np.float64)
    prec = np.asarray(prec, np.float64)
    if mu.ndim != 2 or prec.shape != (mu.shape[0], mu.shape[1], mu.shape[1]):
        raise ValueError(f"NGnet needs mu (K, D) and prec (K, D, D); got {mu.shape} and {prec.shape}")
    problem = unit_problem(mu, prec)
    if problem:
        raise ValueError(f"NGnet unit {problem[0]}: {problem[1]}")
    prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
    sign, logdet = np.linalg.slogdet(prec)
    # cast by numpy, then moved: jnp.asarray would run an XLA op (a compile at start-up) for each
    return NGnet(*(jax.device_put(np.asarray(a, dtype)) for a in (mu, prec, 0.5 * logdet)))


def from_covariances(mu, sigma, dtype=jnp.float32) -> NGnet:
    """Build an NGnet from centres (K, D) and covariances (K, D, D)."""
    return from_precisions(mu, np.linalg.inv(np.asarray(sigma, np.float64)), dtype)


def log_gaussians(net: NGnet, x: jax.Array) -> jax.Array:
    """log G_k(x) up to the shared constant -(D/2) log 2π, for every unit k."""
    diff = x[None, :] - net.mu
    maha = jnp.einsum("ki,kij,kj->k", diff, net.prec, diff)
    return net.half_logdet - 0.5 * maha


def features(net: NGnet, x: jax.Array) -> jax.Array:
    """φ(x) of eq. (7): normalised Gaussians, sums to one."""
    return jax.nn.softmax(log_gaussians(net, x))


# ----------------------------------------------------------------------------------------------
# Nearest-BF distances, eqs. (14)-(15)


def nearest_distances(
    net: NGnet, cp_matrix, norm: str = "l2", floor: str = "eig", inf_threshold: float = 500.0
) -> np.ndarray:
    """d_n^Q(k) of eq. (15) for every unit, in the trajectory space Q = Ĉ_p·X (float64 numpy).

    ``norm``: "l2" (paper) or "max" (reference maze agents). ``floor`` is d_min^Q(k) of footnote 1:
    "eig" = the largest eigenvalue of Σ_k^Q = Ĉ_p Σ_k Ĉ_pᵀ (paper), "std" = its square root (the
    reference implementation), "none" = no floor. Eigenvalues above ``inf_threshold``² are treated
    as unbounded directions and ignored (docs/algorithms.md#nearest-bf-distance).
    """
    if norm not in ("l2", "max"):
        raise ValueError(f"norm must be 'l2' or 'max', got {norm!r}")
    if floor not in ("eig", "std", "none"):
        raise ValueError(f"floor must be 'eig', 'std' or 'none', got {floor!r}")
    cp = np.asarray(cp_matrix, np.float64)
    centres = np.asarray(net.mu, np.float64) @ cp.T  # (K, Q)
    diff = centres[:, None, :] - centres[None, :, :]
    dist = np.linalg.norm(diff, axis=-1) if norm == "l2" else np.abs(diff).max(-1)
    np.fill_diagonal(dist, np.inf)
    nn = dist.min(axis=1)
    if net.size == 1:
        nn = np.zeros(1)
    if floor == "none":
        return nn
    sigma_q = cp @ net.covariance @ cp.T  # (K, Q, Q)
    eig = np.linalg.eigvalsh(sigma_q)
    eig = np.where(eig < inf_threshold**2, eig, -np.inf).max(axis=1)
    eig = np.where(np.isfinite(eig), eig, inf_threshold**2)
    lower = eig if floor == "eig" else np.sqrt(eig)
    return np.maximum(nn, lower)


# ----------------------------------------------------------------------------------------------
# Basis-function sets


@functools.partial(jax.jit, static_argnums=(1, 2))
def _grid_draws(key: jax.Array, n: int, std_noise: float):
    """The random draws of :func:`grid_set` in one compiled function (as eager ops each would be a
    compile at start-up): centre noise N(0, 1) (n, 2), std factors U(1-std_noise, 1+std_noise)
    (n, 2) and orientations U(0, π) (n,)."""
    k_c, k_s, k_r = jax.random.split(key, 3)
    return (jax.random.normal(k_c, (n, 2)),
            jax.random.uniform(k_s, (n, 2), minval=1 - std_noise, maxval=1 + std_noise),
            jax.random.uniform(k_r, (n,), maxval=np.pi))


def grid_set(
    key: jax.Array,
    per_axis: int = 8,
    low: float = -1.15,
    high: float = 1.15,
    centre_noise: float = 0.03,
    std: float = 0.12,
    std_noise: float = 0.3,
) -> NGnet:
    """The navigation set of §V-A: ``per_axis``² units on a grid over [low, high]², with seeded
    Gaussian noise on each centre (std ``centre_noise``) and a random covariance per unit (axis
    stds ``std``·U(1-std_noise, 1+std_noise), random orientation).

    The defaults mimic the reference 64-unit file (centres over about [-1.15, 1.15]², per-axis
    std 0.08-0.17, full covariances).
    """
    n = per_axis * per_axis
    g = np.linspace(low, high, per_axis)
    grid = np.stack(np.meshgrid(g, g, indexing="xy"), -1).reshape(n, 2)
    noise, u_std, ang = _grid_draws(key, n, std_noise)
    mu = grid + centre_noise * np.asarray(noise, np.float64)
    stds = std * np.asarray(u_std)  # float32, as the sets of every run so far were made
    ang = np.asarray(ang, np.float64)
    rot = np.stack([np.cos(ang), -np.sin(ang), np.sin(ang), np.cos(ang)], -1).reshape(n, 2, 2)
    sigma = rot @ (stds[:, :, None] ** 2 * np.eye(2)) @ np.swapaxes(rot, 1, 2)
    return from_covariances(mu, sigma)


# ----------------------------------------------------------------------------------------------
# The reference text format (docs/algorithms.md#basis-function-file-format)


class DatFormatError(ValueError):
    """A malformed basis-function file; the message names the file and line."""


DATA_DIR = Path(__file__).resolve().parents[1] / "data"  # wfjax/data: the project's generated sets


def package_data(path) -> Path:
    """``path`` itself when absolute, else the file of that name in the package's data folder."""
    path = Path(path)
    return path if path.is_absolute() else DATA_DIR / path


def load_dat(path, dtype=jnp.float32) -> NGnet:
    """Read a basis-function set in the reference ``.dat`` text format (units in file order)."""
    path = Path(path)
    if path.exists() and not path.is_file():
        raise DatFormatError(f"basis-function file {path} is not a regular file (a folder, device or pipe)")
    if not path.is_file():
        raise FileNotFoundError(f"basis-function file not found: {path}")
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError as e:
        raise DatFormatError(f"basis-function file {path} is not a text file (byte {e.start}: {e.reason})") from None
    mus, precs, starts = [], [], []
    i = 0

    def fail(msg: str, lineno: int):
        raise DatFormatError(f"{path}:{lineno + 1}: {msg} (line: {lines[lineno].strip()!r})"
                             if lineno < len(lines) else f"{path}: {msg} (unexpected end of file)")

    def number(tok: str, lineno: int) -> float:
        try:
            return float(tok)
        except ValueError:
            fail(f"expected a number, got {tok!r}", lineno)

    def block_end(j: int) -> int:
        while j < len(lines) and lines[j].split() != ["end"]:
            j += 1
        if j >= len(lines):
            fail("missing 'end'", j)
        return j

    while i < len(lines):
        toks = lines[i].split()
        if not toks or toks == ["end"]:
            i += 1
            continue
        if toks[0] != "TGaussianUnit":
            fail("expected 'TGaussianUnit <index>' or 'end'", i)
        starts.append(i)
        mu, prec = None, None
        i += 1
        while i < len(lines) and lines[i].split() != ["end"]:
            toks = lines[i].split()
            if not toks:
                i += 1
                continue
            key = toks[0]
            if key == "Wt":
                i = block_end(i + 1) + 1
            elif key == "mu":
                i += 1
                n = None
                vals = {}
                while i < len(lines) and lines[i].split() != ["end"]:
                    t = lines[i].split()
                    if t and t[0] == "dim1" and len(t) == 2:
                        n = int(number(t[1], i))
                    elif t and t[0] == "val" and len(t) == 3:
                        vals[int(number(t[1], i))] = number(t[2], i)
                    elif t:
                        fail("expected 'dim1 <n>' or 'val <i> <v>' inside mu", i)
                    i += 1
                if n is None:
                    fail("mu block has no 'dim1'", i)
                if any(k < 0 or k >= n for k in vals):
                    fail(f"mu index out of range 0..{n - 1}", i)
                mu = np.zeros(n)
                for k, v in vals.items():
                    mu[k] = v
                i += 1
            elif key == "invSigma":
                i += 1
                rows = cols = None
                mat = {}
                while i < len(lines) and lines[i].split() != ["end"]:
                    t = lines[i].split()
                    if t and t[0] == "rows" and len(t) == 2:
                        rows = int(number(t[1], i))
                    elif t and t[0] == "cols" and len(t) == 2:
                        cols = int(number(t[1], i))
                    elif t and t[0] == "row":
                        if cols is None or len(t) != cols + 2:
                            fail(f"row needs an index and {cols} values", i)
                        mat[int(number(t[1], i))] = [number(v, i) for v in t[2:]]
                    elif t:
                        fail("expected 'rows', 'cols' or 'row' inside invSigma", i)
                    i += 1
                if rows is None or cols != rows or sorted(mat) != list(range(rows)):
                    fail("invSigma must be square with every row given", i)
                prec = np.array([mat[r] for r in range(rows)])
                i += 1
            elif key == "sig2":
                i += 1
            else:
                fail(f"unknown key {key!r} inside TGaussianUnit", i)
        if i >= len(lines):
            fail("unit has no closing 'end'", i)
        if mu is None or prec is None:
            fail("unit needs both mu and invSigma", i)
        if prec.shape[0] != mu.shape[0]:
            fail(f"invSigma is {prec.shape[0]}x{prec.shape[0]} but mu has dim {mu.shape[0]}", i)
        if mus and mu.shape != mus[0].shape:
            fail("all units must have the same dimension", i)
        mus.append(mu)
        precs.append(prec)
        i += 1
    if not mus:
        raise DatFormatError(f"{path}: no TGaussianUnit found")
    problem = unit_problem(np.stack(mus), np.stack(precs))
    if problem:
        k, why = problem
        raise DatFormatError(f"{path}:{starts[k] + 1}: unit {k} ({lines[starts[k]].strip()}): {why}")
    return from_precisions(np.stack(mus), np.stack(precs), dtype)


def save_dat(net: NGnet, path) -> None:
    """Write ``net`` in the reference ``.dat`` text format (atomically)."""
    mu = np.asarray(net.mu, np.float64)
    prec = np.asarray(net.prec, np.float64)
    k, d = mu.shape
    out = []
    for u in range(k):
        out.append(f"  TGaussianUnit {u}")
        out += ["    Wt", "      rows 1", f"      cols {d + 2}", "      row 0 " + " ".join(["0"] * (d + 2)), "    end"]
        out += ["    mu", f"      dim1 {d}"] + [f"      val {i} {float(mu[u, i])!r}" for i in range(d)] + ["    end"]
        out += ["    invSigma", f"      rows {d}", f"      cols {d}"]
        out += [f"      row {r} " + " ".join(repr(float(v)) for v in prec[u, r]) for r in range(d)]
        out += ["    end", "    sig2 1e-12", "  end"]
    out.append("end")
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(out) + "\n")
    tmp.replace(path)

