"""``method=nac`` in the training loop: the maze trains to finite numbers and the actor moves; every
executed action lies in its choice's constraint region (a hand check of eq. 13's ball and I_R, and
WF-DCOB's own projection leaving it unchanged); the stored sample's ψ is the compatible feature of
the choice (jax.grad of log π); greedy is the mean action (nac.greedy); sweeps over the NAC values
reach the learners; bad options are one-line errors before compilation; the checkpoint holds the
critic and a resumed run equals a straight one bit for bit; evaluation runs."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wfjax.cli import library
from wfjax.core import nac, wirefit
from wfjax.core.action_sets import WFDCOB
from wfjax.core.schema import WFDCOBConfig

sys.path.insert(0, str(Path(__file__).parent))
from _shared import TINY, one_line, train  # noqa: E402

NAC = ["method=nac", "seeds=2", "episodes=4", "chunk=50", "method.update_every=5", "progress=false"]


@pytest.fixture(scope="module")
def maze():
    """A trained maze batch of two learners (the actor updated every 5 actions)."""
    b = library.batch(*NAC)
    return b, b.run().carry


def test_maze_trains_to_finite_numbers_and_the_actor_moves(maze):
    b, (L, rec) = maze
    assert np.all(np.asarray(L.ep.n) == 4) and np.all(np.asarray(L.ep.bad) < 0)
    assert np.all(np.isfinite(np.asarray(rec.returns))) and np.all(np.asarray(rec.lengths) > 0)
    W = np.asarray(L.agent.params.W)
    assert W.shape == (2, 3, b.aset.net.size) and np.all(np.isfinite(W)) and np.abs(W).max() > 0
    assert np.all(np.isfinite(np.asarray(L.agent.params.theta))) and np.abs(np.asarray(L.agent.params.theta)).max() > 0
    assert L.agent.critic.stats.A.shape == (2, b.aset.net.size * 4, b.aset.net.size * 4)  # K + (1+Q)K, Q = 2


def test_the_incremental_critic_trains_the_maze():
    """``method.critic=td``: O(K + |W|) statistics per learner (no LSTD matrix), finite, moving v, w and W."""
    b = library.batch(*NAC, "method.critic=td")
    L, rec = b.run().carry
    K = b.aset.net.size
    st = L.agent.critic.stats
    assert isinstance(st, nac.TDStats) and st.v.shape == (2, K) and st.w.shape == (2, 3 * K)
    assert np.all(np.isfinite(np.asarray(rec.returns))) and np.all(np.asarray(L.ep.bad) < 0)
    for a in (st.v, st.w, L.agent.params.W):
        assert np.all(np.isfinite(np.asarray(a))) and np.abs(np.asarray(a)).max() > 0


def _wfdcob(aset):
    """WF-DCOB on the same geometry and I_R, its eq. 13 ball in the NAC's norm (an independent projection)."""
    cfg = WFDCOBConfig(interval_ranges=aset.interval_ranges, Fn=aset.Fn, norm=aset.norm, dn_floor=aset.dn_floor,
                       project_norm=aset.region_norm)
    return WFDCOB.from_config(cfg, net=aset.net, cp_matrix=aset.cp_matrix, cd_matrix=aset.cd_matrix, dt=aset.dt,
                              max_action_steps=aset.max_action_steps)


def test_every_executed_action_lies_in_its_region(maze):
    """Thirty iterations of the loop: each learner's running choice (i, u) has g in its range of I_R and
    q_trg within F_n·d_n^Q(k) of C_p(μ_k) (by hand, float64), WF-DCOB's projection leaves u unchanged,
    the execution targets q_trg, and u = S_i(z) of the stored sample (its mean is that of the W the
    choice was made with: an actor step due at the same decision comes after it)."""
    b, carry = maze
    aset = b.aset
    reg = nac.regions(_wfdcob(aset))  # the regions read off a WF-DCOB set: the same as the NAC's own
    for mine, ref in zip(aset.regions, reg):
        np.testing.assert_array_equal(np.asarray(mine), np.asarray(ref))
    wf = _wfdcob(aset)
    it = jax.jit(b.trainer.iteration)
    carry = b.init()
    c_k, R_k = np.asarray(reg.centre, np.float64), np.asarray(reg.radius, np.float64)
    lo, hi = np.asarray(reg.g_lo, np.float64), np.asarray(reg.g_hi, np.float64)
    seen = set()
    for _ in range(30):
        carry = it(carry)
        L = carry.learners
        for s in range(2):
            i, u = int(L.choice.i[s]), np.asarray(L.choice.u[s], np.float64)
            seen.add(tuple(np.round(u, 6)))
            assert lo[i] <= u[0] <= hi[i]
            assert np.linalg.norm(u[1:] - c_k[i]) <= R_k[i] * (1 + 1e-6)
            U = jnp.asarray(np.asarray(wf.init_params(None).U))
            U = U.at[i].set(jnp.asarray(u, jnp.float32))
            back = wf.project(wirefit.Wires(jnp.zeros((wf.n_choices, aset.net.size)), U)).U[i]
            np.testing.assert_allclose(np.asarray(back), u, rtol=0, atol=1e-6)
            np.testing.assert_allclose(np.asarray(L.action.exe.qf[s]), u[1:], atol=1e-7)
            smp = jax.tree.map(lambda a: a[s], L.choice.sample)
            np.testing.assert_allclose(np.asarray(nac.squash_choice(smp.z, nac.Regions(*map(jnp.asarray, reg)), i,
                                                                    aset.region_norm)), u, atol=1e-6)
    assert len(seen) > 10  # the actions explore (not the fixed eq. 16 wires)


def test_the_stored_sample_gives_the_compatible_features(maze):
    """ψ of the stored sample equals jax.grad of log N(z; W φ, σ² I) with respect to W."""
    b, (L, _) = maze
    s = jax.tree.map(lambda a: a[0], L.choice.sample)
    W, phi, i = L.agent.params.W[0], L.choice.phi[0], L.choice.i[0]
    psi = nac.sample_features(s, W, i, phi)
    ref = jax.grad(lambda W: nac.log_prob(s.z, W, i, phi, s.sigma))(W)
    np.testing.assert_allclose(np.asarray(psi), np.asarray(ref), rtol=1e-4, atol=1e-5)
    sig = nac.sigma_schedule(b.aset.sigma0, b.aset.sigma_decay, b.aset.sigma_min, L.ep.n[0])
    assert float(s.sigma) == pytest.approx(float(sig), rel=1e-6)  # σ of the choice's episode


def test_greedy_is_the_mean_action(maze):
    b, (L, _) = maze
    params = jax.tree.map(lambda a: a[1], L.agent.params)
    x = L.x[1]
    phi = b.aset.features(x)
    q = b.aset.choice_values(params, phi)
    sel = b.trainer.choose(params, x, phi, q, jax.random.PRNGKey(3))  # tau=None: greedy
    i = int(np.argmax(np.asarray(q)))
    want = nac.greedy(params.W, nac.Regions(*map(jnp.asarray, b.aset.regions)), i, phi, b.aset.region_norm)
    assert int(sel.choice.i) == i
    np.testing.assert_array_equal(np.asarray(sel.choice.u), np.asarray(want))


def test_a_sweep_of_nac_values_reaches_the_learners():
    b = library.batch("method=nac", "seeds=2", "episodes=2", "sweep.method.sigma0=[0.3,1.0]",
                      "sweep.method.actor_step=0.05")
    L = b.init().learners
    np.testing.assert_array_equal(np.asarray(L.agent.critic.hyper.sigma0), np.float32([0.3, 0.3, 1.0, 1.0]))
    np.testing.assert_array_equal(np.asarray(L.agent.critic.hyper.actor_step), np.float32([0.05] * 4))
    assert [r["method.sigma0"] for r in b.learner_table()] == [0.3, 0.3, 1.0, 1.0]
    assert b.config.resolved["sweep"] == {"method.sigma0": [0.3, 1.0], "method.actor_step": [0.05]}


@pytest.mark.parametrize("args, words", [
    (["method=nac", "method.sigma0=0"], "method.sigma0 must be > 0"),
    (["method=nac", "method.actor=dense"], "method.actor must be per_choice or shared, got 'dense'"),
    (["method=nac", "method.critic=gtd"], "method.critic must be lstd or td, got 'gtd'"),
    (["method=nac", "method.sigma_min=2"], "method.sigma_min must be <= method.sigma0"),
    (["method=nac", "sweep.method.sigma0=[0.3,-1]"], "sweep.method.sigma0: method.sigma0 must be > 0"),
    (["method=nac", "sweep.method.critic_lam=[0.5]"], "unknown option 'sweep.method.critic_lam'"),
    (["method=dcob", "sweep.method.sigma0=[0.3]"], "method=dcob has no sweepable options"),
])
def test_bad_nac_options_are_one_line_errors(tmp_path, capsys, args, words):
    assert train(tmp_path, *args) == 2
    err = one_line(capsys.readouterr().err)
    assert words in err, err
    assert not any(tmp_path.iterdir())  # refused before a run folder (or a compile)


def test_the_checkpoint_holds_the_critic_and_the_sample(maze):
    from wfjax.io import checkpoint as ck

    b, (L, _) = maze
    flat = ck.stored(L)
    assert list(flat)[-2:] == ["critic", "sample"] and flat["critic"] is L.agent.critic
    back = ck.from_stored(flat)
    assert jax.tree.structure(back) == jax.tree.structure(L)


@pytest.mark.slow
@pytest.mark.parametrize("critic", ["lstd", "td"])
def test_resume_is_bit_identical_and_evaluation_runs(tmp_path, critic):
    """A sweep of σ0 (4 learners: two per device of a 2-device CPU run), 4 episodes with checkpoints,
    resumed to 8, equals a straight run of 8 (returns.csv byte for byte); the greedy evaluation of the
    resumed run runs and reports finite returns."""
    from wfjax.cli.train import train_main

    base = [a for a in TINY if not a.startswith("episodes=")] + ["method=nac", "method.update_every=5",
                                                                  "sweep.method.sigma0=[0.3,1.0]", f"out={tmp_path}",
                                                                  f"method.critic={critic}"]
    assert train_main(base + ["episodes=4", "name=half", "checkpoint.every_episodes=2",
                              "checkpoint.min_interval_s=0"]) == 0
    assert train_main([f"resume={tmp_path / 'half'}", "episodes=8", "progress=false"]) == 0
    assert train_main(base + ["episodes=8", "name=full"]) == 0
    assert (tmp_path / "half" / "returns.csv").read_bytes() == (tmp_path / "full" / "returns.csv").read_bytes()
    out = library.evaluate(tmp_path / "half", episodes=2, pictures=False)
    greedy = out["policies"]["greedy"]
    assert len(greedy["per_learner"]) == 4 and all(r["episodes_trained"] == 8 for r in greedy["per_learner"])
    assert np.isfinite(greedy["overall"]["mean_return"])


@pytest.mark.slow
@pytest.mark.parametrize("physics", ["mujoco", "mjx"])
def test_jump_trains_on_both_physics_engines(physics):
    """``task=jump method=nac`` (the humanoid's default critic, td) on each engine: two episodes of two
    learners with finite returns, the actor (1+Q, K) = (6, 300) moved, nothing non-finite."""
    b = library.batch("task=jump", "method=nac", "seeds=2", "episodes=2", f"physics={physics}",
                      "method.update_every=5", "progress=false")
    assert b.aset.critic == "td"
    L, rec = b.run().carry
    W = np.asarray(L.agent.params.W)
    assert W.shape == (2, 6, 300) and np.all(np.isfinite(W)) and np.abs(W).max() > 0
    assert np.all(np.asarray(L.ep.n) == 2) and np.all(np.asarray(L.ep.bad) < 0)
    assert np.all(np.isfinite(np.asarray(rec.returns)))
