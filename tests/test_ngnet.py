"""NGnet features (eq. 7), nearest-BF distances (eqs. 14-15 + footnote 1), the .dat format and grid_set,
checked against independent float64 numpy references written here."""

from __future__ import annotations

import re
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wfjax.core import ngnet
from wfjax.core.ngnet import DatFormatError

# ----------------------------------------------------------------------------------------------
# Independent references


def random_net(rng, K, D, spread=1.0):
    """Centres and full covariances with very different determinants (scale spans two decades)."""
    mu = rng.uniform(-spread, spread, size=(K, D))
    A = rng.normal(size=(K, D, D))
    scale = 10.0 ** rng.uniform(-2.0, 0.0, size=K)
    sigma = scale[:, None, None] * (A @ np.swapaxes(A, 1, 2) / D + 0.2 * np.eye(D))
    return mu, sigma


def np_log_gauss(mu, sigma, x, with_det=True):
    """Full log N(x; mu_k, Sigma_k) in float64 (with the 2π constant)."""
    K, D = mu.shape
    out = np.empty(K)
    for k in range(K):
        P = np.linalg.inv(sigma[k])
        d = x - mu[k]
        _, logdet_sigma = np.linalg.slogdet(sigma[k])
        out[k] = -0.5 * D * np.log(2 * np.pi) - 0.5 * d @ P @ d - (0.5 * logdet_sigma if with_det else 0.0)
    return out


def np_features(mu, sigma, x, with_det=True):
    lg = np_log_gauss(mu, sigma, x, with_det)
    lg = lg - lg.max()
    e = np.exp(lg)
    return e / e.sum()


def np_nearest(centres, norm):
    K = centres.shape[0]
    out = np.empty(K)
    for k in range(K):
        best = np.inf
        for j in range(K):
            if j == k:
                continue
            d = centres[j] - centres[k]
            dist = np.sqrt(np.sum(d * d)) if norm == "l2" else np.max(np.abs(d))
            best = min(best, dist)
        out[k] = best
    return out


def parse_dat_independently(text):
    """A minimal, separate reader of the reference format: returns mu (K, D), prec (K, D, D)."""
    mus, precs = [], []
    cur_mu, cur_rows, section = {}, {}, None
    for line in text.splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] == "TGaussianUnit":
            cur_mu, cur_rows, section = {}, {}, None
        elif t[0] in ("Wt", "mu", "invSigma"):
            section = t[0]
        elif t[0] == "val" and section == "mu":
            cur_mu[int(t[1])] = float(t[2])
        elif t[0] == "row" and section == "invSigma":
            cur_rows[int(t[1])] = [float(v) for v in t[2:]]
        elif t[0] == "sig2":
            mus.append([cur_mu[i] for i in range(len(cur_mu))])
            precs.append([cur_rows[i] for i in range(len(cur_rows))])
            section = None
    return np.array(mus), np.array(precs)


# ----------------------------------------------------------------------------------------------
# Features, eq. (7)


@pytest.mark.parametrize("K,D,seed", [(6, 2, 0), (9, 3, 1), (4, 5, 2)])
def test_features_match_float64_reference(K, D, seed):
    rng = np.random.default_rng(seed)
    mu, sigma = random_net(rng, K, D)
    net = ngnet.from_covariances(mu, sigma)
    f = jax.jit(ngnet.features)
    for _ in range(20):
        x = rng.uniform(-1.5, 1.5, size=D)
        got = np.asarray(f(net, jnp.asarray(x, jnp.float32)), np.float64)
        want = np_features(mu, sigma, x)
        np.testing.assert_allclose(got, want, rtol=2e-3, atol=2e-6)
        assert got.min() >= 0.0
        assert abs(got.sum() - 1.0) < 1e-5


def test_features_float64_tight_and_log_gaussians():
    rng = np.random.default_rng(7)
    mu, sigma = random_net(rng, 7, 3)
    with jax.enable_x64(True):
        net = ngnet.from_covariances(mu, sigma, dtype=jnp.float64)
        for _ in range(10):
            x = rng.uniform(-1.5, 1.5, size=3)
            got = np.asarray(ngnet.features(net, jnp.asarray(x)))
            np.testing.assert_allclose(got, np_features(mu, sigma, x), rtol=1e-10, atol=1e-14)
            assert abs(got.sum() - 1.0) < 1e-12
            # log_gaussians = log N(x) + (D/2) log 2π (the shared constant is dropped)
            lg = np.asarray(ngnet.log_gaussians(net, jnp.asarray(x)))
            np.testing.assert_allclose(lg, np_log_gauss(mu, sigma, x) + 1.5 * np.log(2 * np.pi), rtol=1e-10,
                                       atol=1e-10)


def test_determinant_factor_matters():
    """Two co-located units with different covariances: without √det Σ⁻¹ both would get ½ at the
    centre; with it the narrow unit dominates."""
    mu = np.zeros((2, 2))
    sigma = np.stack([0.01 * np.eye(2), 1.0 * np.eye(2)])
    net = ngnet.from_covariances(mu, sigma)
    x = np.zeros(2)
    got = np.asarray(ngnet.features(net, jnp.asarray(x, jnp.float32)))
    with_det = np_features(mu, sigma, x, with_det=True)
    without = np_features(mu, sigma, x, with_det=False)
    assert abs(without[0] - 0.5) < 1e-12  # the test is sensitive to the factor
    np.testing.assert_allclose(got, with_det, rtol=1e-5)
    np.testing.assert_allclose(with_det, [100 / 101, 1 / 101], rtol=1e-12)
    # and on a random net with spread determinants the two references differ materially
    rng = np.random.default_rng(3)
    mu, sigma = random_net(rng, 8, 2)
    x = rng.uniform(-1, 1, 2)
    assert np.abs(np_features(mu, sigma, x) - np_features(mu, sigma, x, with_det=False)).max() > 1e-2
    got = np.asarray(ngnet.features(ngnet.from_covariances(mu, sigma), jnp.asarray(x, jnp.float32)))
    np.testing.assert_allclose(got, np_features(mu, sigma, x), rtol=2e-3, atol=2e-6)


def test_features_stable_far_away():
    """Log-sum-exp: far from every centre the raw Gaussians underflow, the features must not."""
    rng = np.random.default_rng(11)
    mu, sigma = random_net(rng, 5, 2)
    net = ngnet.from_covariances(mu, sigma)
    x = np.array([40.0, -35.0])
    got = np.asarray(ngnet.features(net, jnp.asarray(x, jnp.float32)))
    assert np.all(np.isfinite(got))
    assert abs(got.sum() - 1.0) < 1e-5
    want = np_features(mu, sigma, x)
    assert int(np.argmax(got)) == int(np.argmax(want))


def test_from_precisions_symmetrises_and_validates():
    mu = np.zeros((1, 2))
    P = np.array([[[2.0, 0.4], [0.0, 3.0]]])  # asymmetric: should become [[2, .2], [.2, 3]]
    net = ngnet.from_precisions(mu, P)
    np.testing.assert_allclose(np.asarray(net.prec[0]), [[2.0, 0.2], [0.2, 3.0]], rtol=1e-6)
    np.testing.assert_allclose(float(net.half_logdet[0]), 0.5 * np.log(2 * 3 - 0.04), rtol=1e-6)
    with pytest.raises(ValueError):
        ngnet.from_precisions(mu, np.array([[[1.0, 0.0], [0.0, -1.0]]]))  # not positive definite
    with pytest.raises(ValueError):
        ngnet.from_precisions(np.zeros((2, 2)), np.stack([np.eye(3)] * 2))  # shape mismatch
    assert net.size == 1 and net.dim == 2


# ----------------------------------------------------------------------------------------------
# The shared maze file


def test_maze_file_features(shared_data):
    path = shared_data / "maze2d_ngnet64.dat"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    net = ngnet.load_dat(path)
    assert net.size == 64 and net.dim == 2
    mu, prec = parse_dat_independently(path.read_text())
    assert mu.shape == (64, 2) and prec.shape == (64, 2, 2)
    np.testing.assert_allclose(np.asarray(net.mu), mu, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(np.asarray(net.prec), 0.5 * (prec + np.swapaxes(prec, 1, 2)), rtol=1e-6)
    sigma = np.linalg.inv(prec)
    # docs/algorithms.md#the-mazes-sets: centres over about [-1.15, 1.15]², per-axis std 0.076-0.167,
    # non-diagonal P
    assert np.abs(mu).max() < 1.3
    std = np.sqrt(np.diagonal(sigma, axis1=1, axis2=2))
    assert 0.07 < std.min() and std.max() < 0.17
    assert np.abs(prec[:, 0, 1]).max() > 1.0
    f = jax.jit(ngnet.features)
    rng = np.random.default_rng(5)
    for x in list(rng.uniform(-1.0, 1.0, size=(30, 2))) + [mu[0], mu[37], np.array([-0.8, 0.1])]:
        got = np.asarray(f(net, jnp.asarray(x, jnp.float32)), np.float64)
        np.testing.assert_allclose(got, np_features(mu, sigma, x), rtol=2e-3, atol=1e-6)
        assert abs(got.sum() - 1.0) < 1e-5
    # docs/algorithms.md#the-mazes-sets: max-norm nearest-centre distances 0.231-0.326
    nn = ngnet.nearest_distances(net, np.eye(2), norm="max", floor="none")
    np.testing.assert_allclose(nn, np_nearest(mu, "max"), rtol=1e-6)
    assert 0.225 < nn.min() < 0.235 and 0.32 < nn.max() < 0.33


# ----------------------------------------------------------------------------------------------
# .dat round trip and malformed files


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    mu, sigma = random_net(rng, 5, 3)
    net = ngnet.from_covariances(mu, sigma)
    path = tmp_path / "net.dat"
    ngnet.save_dat(net, path)
    assert not (tmp_path / "net.dat.tmp").exists()
    text = path.read_text()
    assert "np.float" not in text  # numpy>=2 scalar reprs are not numbers (an earlier bug)
    # the layout of docs/algorithms.md#basis-function-file-format (one item per line, index first,
    # closing 'end')
    assert re.search(r"^\s*TGaussianUnit 4$", text, re.M)
    assert re.search(r"^\s*dim1 3$", text, re.M)
    assert re.search(r"^\s*val 2 -?[0-9.e+-]+$", text, re.M), text[:400]
    assert re.search(r"^\s*row 2 (-?[0-9.e+-]+ ){2}-?[0-9.e+-]+$", text, re.M)
    assert text.rstrip().splitlines()[-1].strip() == "end"
    back = ngnet.load_dat(path)
    np.testing.assert_array_equal(np.asarray(back.mu), np.asarray(net.mu))
    np.testing.assert_allclose(np.asarray(back.prec), np.asarray(net.prec), rtol=1e-7)
    np.testing.assert_allclose(np.asarray(back.half_logdet), np.asarray(net.half_logdet), rtol=1e-6)
    # units kept in file order, and the independent reader agrees
    mu_i, prec_i = parse_dat_independently(text)
    np.testing.assert_allclose(mu_i, np.asarray(net.mu), rtol=1e-7)
    np.testing.assert_allclose(prec_i, np.asarray(net.prec), rtol=1e-7)


def test_save_load_round_trip_float64_exact(tmp_path):
    rng = np.random.default_rng(4)
    mu, sigma = random_net(rng, 4, 2)
    with jax.enable_x64(True):
        net = ngnet.from_covariances(mu, sigma, dtype=jnp.float64)
        ngnet.save_dat(net, tmp_path / "n.dat")
        back = ngnet.load_dat(tmp_path / "n.dat", dtype=jnp.float64)
        np.testing.assert_array_equal(np.asarray(back.mu), np.asarray(net.mu))
        np.testing.assert_array_equal(np.asarray(back.prec), np.asarray(net.prec))


def write_dat_independently(path, mu, prec):
    """The reference layout (docs/algorithms.md#basis-function-file-format), written here without save_dat."""
    out = []
    for k in range(mu.shape[0]):
        d = mu.shape[1]
        out += [f"  TGaussianUnit {k}", "    Wt", "      rows 1", f"      cols {d}",
                "      row 0 " + " ".join("0" for _ in range(d)), "    end", "    mu", f"      dim1 {d}"]
        out += [f"      val {i} {float(mu[k, i]):.17g}" for i in range(d)] + ["    end"]
        out += ["    invSigma", f"      rows {d}", f"      cols {d}"]
        out += [f"      row {r} " + " ".join(f"{float(v):.17g}" for v in prec[k, r]) for r in range(d)]
        out += ["    end", "    sig2 1e-12", "  end"]
    out.append("end")
    path.write_text("\n".join(out) + "\n")


def test_load_independently_written_file(tmp_path):
    rng = np.random.default_rng(6)
    mu, sigma = random_net(rng, 5, 3)
    prec = np.linalg.inv(sigma)
    write_dat_independently(tmp_path / "w.dat", mu, prec)
    with jax.enable_x64(True):
        net = ngnet.load_dat(tmp_path / "w.dat", dtype=jnp.float64)
        np.testing.assert_array_equal(np.asarray(net.mu), mu)
        np.testing.assert_allclose(np.asarray(net.prec), 0.5 * (prec + np.swapaxes(prec, 1, 2)), rtol=1e-15)
        np.testing.assert_allclose(np.asarray(net.half_logdet), 0.5 * np.linalg.slogdet(prec)[1], rtol=1e-12)


@pytest.fixture
def dat_lines(tmp_path):
    """Lines of a valid 2-unit, 2-D file written by save_dat."""
    rng = np.random.default_rng(9)
    mu, sigma = random_net(rng, 2, 2)
    path = tmp_path / "ok.dat"
    write_dat_independently(path, mu, np.linalg.inv(sigma))
    ngnet.load_dat(path)  # valid as written
    return path.read_text().splitlines()


def _write(tmp_path, lines):
    p = tmp_path / "bad.dat"
    p.write_text("\n".join(lines) + "\n")
    return p


def _index(lines, stripped, nth=0):
    hits = [i for i, line in enumerate(lines) if line.strip() == stripped or line.strip().startswith(stripped)]
    return hits[nth]


def _assert_names_line(exc_info, path, lineno):
    msg = str(exc_info.value)
    assert f"{path}:{lineno}:" in msg, msg


def test_dat_bad_number(tmp_path, dat_lines):
    i = _index(dat_lines, "val 1")
    dat_lines[i] = "      val 1 0.3x"
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, i + 1)
    assert "0.3x" in str(e.value)


def test_dat_bad_number_in_invsigma(tmp_path, dat_lines):
    i = _index(dat_lines, "row 1")  # invSigma of unit 0 (Wt has only row 0)
    toks = dat_lines[i].split()
    toks[2] = "nope"
    dat_lines[i] = "      " + " ".join(toks)
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, i + 1)


@pytest.mark.parametrize("row", ["row 0 1.0", "row 0 1.0 2.0 3.0"])
def test_dat_wrong_row_length(tmp_path, dat_lines, row):
    i = _index(dat_lines, "invSigma", nth=1) + 3  # first row of unit 1's invSigma
    assert dat_lines[i].split()[0] == "row"
    dat_lines[i] = "      " + row
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, i + 1)


def test_dat_missing_block_end(tmp_path, dat_lines):
    mu_start = _index(dat_lines, "mu")
    end = next(j for j in range(mu_start, len(dat_lines)) if dat_lines[j].strip() == "end")
    del dat_lines[end]  # mu block of unit 0 never closed: the next line ('invSigma') is reported
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, end + 1)
    assert "invSigma" in str(e.value)


def test_dat_missing_unit_end(tmp_path, dat_lines):
    sig = _index(dat_lines, "sig2")
    assert dat_lines[sig + 1].strip() == "end"
    del dat_lines[sig + 1]  # unit 0 never closed: 'TGaussianUnit 1' is met inside it
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, sig + 2)
    assert "TGaussianUnit" in str(e.value)


def test_dat_truncated_file(tmp_path, dat_lines):
    p = _write(tmp_path, dat_lines[: _index(dat_lines, "sig2") + 1])
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    assert str(p) in str(e.value)


def test_dat_empty_and_missing(tmp_path):
    p = _write(tmp_path, ["end"])
    with pytest.raises(DatFormatError):
        ngnet.load_dat(p)
    with pytest.raises(FileNotFoundError):
        ngnet.load_dat(tmp_path / "nope.dat")


@pytest.mark.parametrize("key", ["rows", "cols"])
def test_dat_rows_without_value(tmp_path, dat_lines, key):
    i = _index(dat_lines, "invSigma") + (1 if key == "rows" else 2)
    assert dat_lines[i].split()[0] == key
    dat_lines[i] = "      " + key
    p = _write(tmp_path, dat_lines)
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    _assert_names_line(e, p, i + 1)


# ----------------------------------------------------------------------------------------------
# Nearest-BF distances, eqs. (14)-(15), footnote 1


def _np_floor(sigma, cp, kind, thr=500.0):
    out = []
    for s in sigma:
        ev = np.linalg.eigvalsh(cp @ s @ cp.T)
        ev = ev[ev < thr**2]
        e = ev.max() if ev.size else thr**2
        out.append(e if kind == "eig" else np.sqrt(e))
    return np.array(out)


CP_SELECT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Q = (x0, x2) of a 3-D state


@pytest.mark.parametrize("norm", ["l2", "max"])
@pytest.mark.parametrize("cp", [CP_SELECT, np.array([[0.5, 1.0, -0.3], [0.0, 2.0, 0.7]])], ids=["select", "dense"])
def test_nearest_distances_brute_force(norm, cp):
    rng = np.random.default_rng(21)
    mu, sigma = random_net(rng, 12, 3)
    sigma = sigma * 0.05  # floors comparable to the centre spacing: some units floored, some not
    net = ngnet.from_covariances(mu, sigma)
    mu32 = np.asarray(net.mu, np.float64)
    nn = np_nearest(mu32 @ cp.T, norm)
    np.testing.assert_allclose(ngnet.nearest_distances(net, cp, norm, "none"), nn, rtol=1e-9)
    for kind in ("eig", "std"):
        floor = _np_floor(sigma, cp, kind)
        want = np.maximum(nn, floor)
        got = ngnet.nearest_distances(net, cp, norm, kind)
        np.testing.assert_allclose(got, want, rtol=1e-4)
    # the test exercises both branches of the max for the 'std' floor
    std = _np_floor(sigma, cp, "std")
    assert np.any(std > nn) and np.any(std < nn)


def test_nearest_distances_selection_ignores_other_dims():
    """With C_p selecting (x0, x2), moving the centres along x1 must not change anything, and the
    floor uses C_p Σ C_pᵀ (the x1 variance is irrelevant)."""
    mu = np.array([[0.0, 0.0, 0.0], [0.3, 5.0, 0.1], [1.0, -7.0, 1.0]])
    sigma = np.stack([np.diag([0.04, 100.0, 0.01]), np.diag([0.01, 100.0, 0.09]), np.diag([1e-4, 1e4, 1e-4])])
    net = ngnet.from_covariances(mu, sigma)
    got_eig = ngnet.nearest_distances(net, CP_SELECT, "l2", "eig")
    got_std = ngnet.nearest_distances(net, CP_SELECT, "max", "std")
    d01 = np.hypot(0.3, 0.1)
    d12 = np.hypot(0.7, 0.9)
    np.testing.assert_allclose(got_eig, [max(d01, 0.04), max(d01, 0.09), max(d12, 1e-4)], rtol=1e-5)
    np.testing.assert_allclose(got_std, [max(0.3, 0.2), max(0.3, 0.3), max(0.9, 0.01)], rtol=1e-5)
    # unit 0 widened 25x: its std floor (1.0 in Q, while its x1 std is 50) now dominates the distance 0.3
    big = ngnet.from_covariances(mu, sigma * np.array([25.0, 1.0, 1.0])[:, None, None])
    np.testing.assert_allclose(ngnet.nearest_distances(big, CP_SELECT, "max", "std"), [1.0, 0.3, 0.9], rtol=1e-5)


def test_nearest_distances_infinite_threshold():
    """Eigenvalues ≥ threshold² are unbounded directions: ignored; all unbounded -> threshold²."""
    mu = np.array([[0.0, 0.0], [0.1, 0.0]])
    sigma = np.stack([np.diag([1e6, 0.25]), np.diag([1e6, 1e6])])
    net = ngnet.from_covariances(mu, sigma)
    got = ngnet.nearest_distances(net, np.eye(2), "l2", "eig", inf_threshold=500.0)
    np.testing.assert_allclose(got, [0.25, 500.0**2], rtol=1e-5)
    got = ngnet.nearest_distances(net, np.eye(2), "l2", "std", inf_threshold=500.0)
    np.testing.assert_allclose(got, [0.5, 500.0], rtol=1e-5)


def test_nearest_distances_argument_checks():
    net = ngnet.from_covariances(np.zeros((2, 2)) + [[0, 0], [1, 0]], np.stack([np.eye(2)] * 2))
    with pytest.raises(ValueError):
        ngnet.nearest_distances(net, np.eye(2), norm="l1")
    with pytest.raises(ValueError):
        ngnet.nearest_distances(net, np.eye(2), floor="min")


# ----------------------------------------------------------------------------------------------
# grid_set


def test_grid_set():
    key = jax.random.PRNGKey(0)
    net = ngnet.grid_set(key)
    assert net.size == 64 and net.dim == 2
    again = ngnet.grid_set(key)
    np.testing.assert_array_equal(np.asarray(net.mu), np.asarray(again.mu))
    other = ngnet.grid_set(jax.random.PRNGKey(1))
    assert not np.allclose(np.asarray(net.mu), np.asarray(other.mu))
    mu = np.asarray(net.mu, np.float64)
    g = np.linspace(-1.15, 1.15, 8)
    grid = np.stack(np.meshgrid(g, g, indexing="xy"), -1).reshape(64, 2)
    assert np.abs(mu - grid).max() < 0.2  # noisy grid, std 0.03
    assert np.abs(mu - grid).max() > 1e-3
    sig = net.covariance
    assert np.all(np.linalg.eigvalsh(sig) > 0)
    std = np.sqrt(np.diagonal(sig, axis1=1, axis2=2))
    assert 0.12 * 0.7 - 1e-6 <= std.min() and std.max() <= 0.12 * 1.3 + 1e-6
    assert np.abs(sig[:, 0, 1]).max() > 1e-4  # full (rotated) covariances
    phi = np.asarray(ngnet.features(net, jnp.array([0.1, -0.2])))
    assert abs(phi.sum() - 1) < 1e-5
    np.testing.assert_allclose(phi, np_features(mu, sig, np.array([0.1, -0.2])), rtol=2e-3, atol=1e-6)


@pytest.mark.parametrize("unit, edit, reason", [
    (0, ("val 1", "      val 1 nan"), "centre mu has a non-finite value"),
    (1, ("row 0", "      row 0 inf 0"), "inverse covariance has a non-finite value"),
    # a negative-definite matrix has a positive determinant in 2-D: the old sign check let it through
    (0, ("row 0", "      row 0 -100 0", "row 1", "      row 1 0 -100"), "not positive definite"),
    (1, ("row 1", "      row 1 30 1"), "not positive definite"),  # indefinite after symmetrising
])
def test_dat_units_that_are_not_gaussians(tmp_path, unit, edit, reason):
    """Issue 14: NaN/inf values and inverse covariances that are not positive definite are
    rejected at load, naming the file, the unit's line and index and the reason."""
    unit_text = textwrap.dedent("""\
        TGaussianUnit {u}
          mu
            dim1 2
            val 0 0.1
            val 1 0.2
          end
          invSigma
            rows 2
            cols 2
            row 0 100 0
            row 1 0 100
          end
        end""")
    units = [unit_text.format(u=u).splitlines() for u in range(2)]
    pairs = list(zip(edit[::2], edit[1::2]))
    for key, new in pairs:
        units[unit][_index(units[unit], key)] = new
    p = tmp_path / "bad.dat"
    p.write_text("\n".join(sum(units, [])) + "\n")
    with pytest.raises(DatFormatError) as e:
        ngnet.load_dat(p)
    msg = str(e.value)
    assert f"{p}:{1 + 13 * unit}:" in msg and f"unit {unit} (TGaussianUnit {unit})" in msg and reason in msg, msg
    assert "\n" not in msg
    with pytest.raises(ValueError, match="unit 1: inverse covariance is not positive definite"):
        ngnet.from_precisions(np.zeros((2, 2)), np.stack([np.eye(2), -np.eye(2)]))
    with pytest.raises(ValueError, match="unit 0: centre mu has a non-finite"):
        ngnet.from_precisions(np.full((1, 2), np.inf), np.eye(2)[None])
