"""Smoke runs of every method on both humanoid tasks (few short episodes, a small basis set), and
the basis-function generators (issue: humanoid learning)."""

import jax
import numpy as np
import pytest

from wfjax.core import basis, ngnet
from wfjax.envs.humanoid_model import JOINT_DIMS, JOINT_HIGH, JOINT_LOW, OBS_DIM
from wfjax.cli.train import compose
from wfjax.train.rollout import rollouts
from wfjax.cli.run import Run


@pytest.fixture(scope="module")
def small_bf(tmp_path_factory):
    net = basis.space_filling(6, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=5)
    path = tmp_path_factory.mktemp("bf") / "bf6.dat"
    ngnet.save_dat(net, path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("task", ["crawl", "jump"])
@pytest.mark.parametrize("method", [["method=dcob"], ["method=wfdcob"], ["method=wf", "method.wires=5"]],
                         ids=["dcob", "wfdcob", "wf"])
def test_smoke_run(tmp_path, small_bf, task, method):
    cfg = compose([f"task={task}", *method, "seeds=2", "episodes=2", "chunk=40", f"bf={small_bf}",
                   "task.env.max_time=0.2", f"out={tmp_path}", "name=r", "progress=false",
                   "checkpoint.enabled=false"])
    run = Run(cfg, tmp_path / "r")
    s = run.train(progress=False)
    L, rec = run.carry
    returns, lengths, outcomes = (np.asarray(a)[:2] for a in (rec.returns, rec.lengths, rec.outcomes))
    assert returns.shape == (2, 2) and np.all(np.isfinite(returns))
    assert np.all((lengths >= 1) & (lengths <= 40))  # 0.2 s = 40 control steps of 5 ms
    assert set(np.unique(outcomes)) <= {1, 3}  # timeout or failure (no success state on the humanoid)
    assert np.array_equal(lengths.sum(1), np.asarray(L.env_steps)[:2])
    assert np.all(np.asarray(L.episode)[:2] == 2) and s["learners"] == 2
    leaves = [np.asarray(a) for a in jax.tree.leaves(L.params)]
    assert all(np.all(np.isfinite(a)) for a in leaves)
    ep = rollouts(run.trainer, jax.tree.map(lambda a: np.asarray(a)[:2], L.params),
                  jax.random.split(jax.random.PRNGKey(0), 2)[:, None], 20, observations=True)
    ret, xs = ep.returns, ep.observations
    assert ret.shape == (2, 1) and np.all(np.isfinite(ret)) and np.all(np.isfinite(xs)) and xs.shape == (2, 1, 21, 21)
    assert (tmp_path / "r" / "returns.csv").is_file() and (tmp_path / "r" / "curve.png").is_file()


def test_space_filling_is_deterministic_and_inside_the_box():
    a = basis.space_filling(20, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=3)
    b = basis.space_filling(20, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, lloyd_iters=3)
    assert np.array_equal(np.asarray(a.mu), np.asarray(b.mu))
    c = np.asarray(a.mu, np.float64)[:, list(JOINT_DIMS)]
    assert np.all(c >= np.asarray(JOINT_LOW) - 1e-6) and np.all(c <= np.asarray(JOINT_HIGH) + 1e-6)
    other = [d for d in range(OBS_DIM) if d not in JOINT_DIMS]
    assert np.all(np.asarray(a.mu)[:, other] == 0)
    prec = np.asarray(a.prec, np.float64)
    assert np.allclose(prec[:, other, other], basis.UNUSED_PRECISION)


def test_em_recovers_two_separated_gaussians_and_is_reproducible():
    import jax

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal([-2, 0], 0.3, (400, 2)), rng.normal([2, 1], 0.5, (400, 2))])
    data = np.zeros((800, 4))
    data[:, [1, 3]] = x
    net, log = basis.fit_em(data, 2, jax.random.PRNGKey(1), (1, 3), 4, iters=60, reg=1e-6)
    net2, _ = basis.fit_em(data, 2, jax.random.PRNGKey(1), (1, 3), 4, iters=60, reg=1e-6)
    assert np.array_equal(np.asarray(net.mu), np.asarray(net2.mu))
    mu = np.asarray(net.mu, np.float64)[:, [1, 3]]
    mu = mu[np.argsort(mu[:, 0])]
    assert np.allclose(mu, [[-2, 0], [2, 1]], atol=0.1)
    cov = np.linalg.inv(np.asarray(net.prec, np.float64)[:, [1, 3]][:, :, [1, 3]])
    stds = np.sort(np.sqrt(np.diagonal(cov, axis1=1, axis2=2)).mean(1))
    assert np.allclose(stds, [0.3, 0.5], atol=0.06)
    ll = np.asarray(log["log_likelihood"])
    assert np.all(np.diff(ll) > -1e-3)  # EM never decreases the likelihood (float32 tolerance)


def test_transitions_never_cross_an_episode_end():
    # one robot, 8 steps, x_t = t; the episode ends at step 3 (x_3 is its last observation)
    xs = np.arange(8, dtype=float)[None, :, None].repeat(2, axis=2)
    dones = np.zeros((1, 8), bool)
    dones[0, 3] = True
    xs[0, 6, 1] = np.nan  # a non-finite observation drops the pairs that use it
    x0, x1 = basis.transitions(xs, dones, horizon=2)
    assert x0[:, 0].tolist() == [0.0, 1.0, 5.0] and x1[:, 0].tolist() == [2.0, 3.0, 7.0]
    # (2, 4) and (3, 5) span the end at 3, (4, 6) has the NaN


@pytest.mark.slow
def test_collect_states_is_reproducible_from_its_seed():
    import jax

    from wfjax.envs.humanoid import Humanoid

    env = Humanoid(task="jump", max_time=0.1)
    a = basis.collect_states(env, jax.random.PRNGKey(3), robots=2, control_steps=30, every=3,
                             low=JOINT_LOW, high=JOINT_HIGH)
    b = basis.collect_states(env, jax.random.PRNGKey(3), robots=2, control_steps=30, every=3,
                             low=JOINT_LOW, high=JOINT_HIGH)
    assert a.shape == (20, 21) and np.array_equal(a, b)
    assert np.all(np.isfinite(a)) and a[:, 0].min() > 0  # torso height stays above the floor


@pytest.mark.parametrize("task", ["crawl", "jump"])
def test_default_humanoid_basis_is_the_bubble_set(task):
    """The default set (decided by benchmarks/humanoid_fidelity.py): 300 repulsion-packed units on the
    five joint angles, spacing and σ of the reference's bubble set (docs/humanoid.md#basis-functions: nearest
    spacing 1.655–1.716 rad, σ = 0.5165), saved with the command and seed that made it; 900 DCOB actions."""
    import json

    from wfjax.cli.make_basis import DATA_DIR
    from wfjax.cli.config import build

    c = build(compose([f"task={task}", "method=dcob"]))
    env, aset = c.env, c.aset
    assert aset.net.size == 300 and aset.n_choices == 900 and aset.net.dim == OBS_DIM
    assert env.config.gains == "reference"
    record = json.loads((DATA_DIR / "humanoid_bubble300.json").read_text())
    assert record["dims"] == list(JOINT_DIMS) and record["seed"] == 0
    assert record["command"] == "python scripts/make_basis.py bubble --units 300"
    assert 1.6 < record["nearest_distance_median"] < 1.75
    prec = np.asarray(aset.net.prec, np.float64)
    sigma = 1.0 / np.sqrt(prec[:, 5, 5])
    assert np.allclose(sigma, sigma[0]) and 0.45 < sigma[0] < 0.55  # isotropic, near the reference's 0.5165
    other = [d for d in range(OBS_DIM) if d not in JOINT_DIMS]
    assert np.allclose(prec[:, other, other], basis.UNUSED_PRECISION)


def test_bubbles_pack_the_box_uniformly_and_deterministically():
    a = basis.bubbles(40, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, iters=100)
    b = basis.bubbles(40, JOINT_LOW, JOINT_HIGH, JOINT_DIMS, OBS_DIM, iters=100)
    assert np.array_equal(np.asarray(a.mu), np.asarray(b.mu))
    c = np.asarray(a.mu, np.float64)[:, list(JOINT_DIMS)]
    assert np.all(c >= np.asarray(JOINT_LOW) + 0.1 - 1e-6) and np.all(c <= np.asarray(JOINT_HIGH) - 0.1 + 1e-6)
    d = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    nn = d.min(1)
    rng = np.random.default_rng(0)  # uniform random centres in the same box: far less even
    r = np.asarray(JOINT_LOW) + 0.1 + (np.asarray(JOINT_HIGH) - np.asarray(JOINT_LOW) - 0.2) * rng.random((40, 5))
    dr = np.sqrt(((r[:, None] - r[None]) ** 2).sum(-1))
    np.fill_diagonal(dr, np.inf)
    cv = lambda m: m.std() / m.mean()  # spread of the nearest-neighbour distances
    assert cv(nn) < 0.12 and cv(dr.min(1)) > 0.2  # measured 0.07 vs 0.21–0.25 (random, 5 seeds)
    assert np.median(nn) > 2 * np.median(dr.min(1))  # the packing spreads the centres apart
