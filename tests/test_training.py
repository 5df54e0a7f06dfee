"""The compiled training loop on the maze (wfjax.train.trainer / wfjax.cli.run): learning reaches the goal
(paper §V-C), determinism, the two schedules (``loop.sync_actions``) agree exactly, a learner does not
depend on the rest of its batch, the per-episode bookkeeping and the run folder, the reference
semantics options, and non-finite updates.

Every training run is built once per test session (shared by the pytest-xdist workers through a file
lock) and equal configs share one compiled chunk through JAX's persistent compilation cache."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
import yaml

from wfjax.core import ngnet
from wfjax.cli.train import compose
from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_SUCCESS, OUTCOME_TIMEOUT
from wfjax.cli.run import NonFiniteError, Run
from wfjax.train.schedules import UNROLLED_ROW_BYTES, UNROLLED_SLOTS, slot_moves
from _shared import shared_once  # noqa: E402


REPO = Path(__file__).resolve().parents[1]
SMALL = ["seeds=2", "episodes=20", "chunk=50"]  # the reference run of most checks
# a step size near float32's largest (a valid value): θ overflows at once, and the next update is non-finite
DIVERGE = "learner.alpha0=3e38"
OPTIONS = ("bootstrap_terminal", "finish_action", "select_before_update")


# -- shared runs --------------------------------------------------------------------------------------
def count_contention(run: Run):
    """Wrap the per-step decision phase so that it counts the control steps at which more learners
    wait than there are decision slots (the bound of ``_decide_some`` is then really exercised)."""
    tr, counts = run.trainer, []
    B = run.n_padded
    M = tr.decide_slots(B) * tr.loop.decide_passes  # decisions per control step at most
    orig = tr._decide_some

    def counted(batch, rec):
        w = (jax.vmap(tr.active)(batch) & batch.action.waiting).sum()
        jax.lax.cond(w > M, lambda: jax.debug.callback(lambda n: counts.append(int(n)), w), lambda: None)
        return orig(batch, rec)

    tr._decide_some = counted
    return lambda: {"slots": M, "batch": B, "contended_steps": len(counts), "max_waiting": max(counts, default=0)}


RUNS = {
    "learn-dcob": (["method=dcob", "seeds=5", "episodes=120", "chunk=100"], None),
    "learn-wfdcob": (["method=wfdcob", "seeds=5", "episodes=120", "chunk=100"], None),
    "small": (SMALL, None),
    "small-again": (SMALL, None),
    "s8-sync": (["seeds=8", "episodes=20", "chunk=50", "loop.sync_actions=true"], None),
    "s8-async": (["seeds=8", "episodes=20", "chunk=200", "loop.sync_actions=false", "loop.decide_fraction=0.25",
                  "loop.decide_passes=1"], count_contention),
    # one slot, passes until no learner waits (the CPU setting) / two slots, at most two passes
    "s8-async-1slot": (["seeds=8", "episodes=20", "chunk=200", "loop.sync_actions=false",
                        "loop.decide_fraction=0.125", "loop.decide_passes=0"], None),
    "s8-async-2x2": (["seeds=8", "episodes=20", "chunk=200", "loop.sync_actions=false",
                      "loop.decide_fraction=0.25", "loop.decide_passes=2"], count_contention),
    "s8-async-mb": (["seeds=8", "episodes=20", "chunk=200", "loop.sync_actions=false", "loop.microbatch=3"], None),
    "nan": (SMALL + [DIVERGE], None),
    **{f"opt-{o}": (SMALL + [f"loop.{o}=true"], None) for o in OPTIONS},
}


class Result:
    def __init__(self, path: Path):
        self.dir = path / "run"
        rec = np.load(self.dir / "records.npz")
        self.returns, self.lengths, self.outcomes = rec["returns"], rec["lengths"], rec["outcomes"]
        self.env_steps = rec["env_steps"]
        self.extra = json.loads((path / "extra.json").read_text())
        self.summary = json.loads((self.dir / "summary.json").read_text())


def build(path: Path, args, patch) -> None:
    cfg = compose(list(args) + ["progress=false", f"out={path}", "name=run"])
    run = Run(cfg, path / "run")
    after = patch(run) if patch else (lambda: {})
    error = None
    try:
        run.train(progress=False)
    except NonFiniteError as e:
        error = str(e)
    L, rec = run.carry
    n = run.n
    np.savez(path / "run" / "records.npz", returns=np.asarray(rec.returns)[:n], lengths=np.asarray(rec.lengths)[:n],
             outcomes=np.asarray(rec.outcomes)[:n], env_steps=np.asarray(L.env_steps)[:n])
    (path / "extra.json").write_text(json.dumps({"error": error, "n_padded": run.n_padded, **after()}))


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    def get(name: str) -> Result:
        args, patch = RUNS[name]
        return Result(shared_once(tmp_path_factory, f"wfjax-training-{name}", lambda p: build(p, args, patch)))

    return get


def same(a: Result, b: Result, learners=slice(None)) -> bool:
    return all(np.array_equal(getattr(a, k)[learners], getattr(b, k)) for k in ("returns", "lengths", "outcomes"))


# -- 1. learning works (§V-C) ----------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("method", ["dcob", "wfdcob"])
def test_every_seed_learns_to_reach_the_goal(trained, method):
    r = trained(f"learn-{method}")
    assert r.returns.shape == (5, 120)
    last = slice(-10, None)
    assert (r.outcomes[:, last] == OUTCOME_SUCCESS).all(), r.outcomes[:, last]
    final = r.returns[:, last].mean(axis=1)
    # the shortest path costs about 0.02-0.03 of the +1 goal reward (paper Fig. 3: about 0.97)
    assert ((final > 0.95) & (final < 1.0)).all(), final
    # and it was learnt: the first episodes mostly leave the map or wander
    assert (r.returns[:, :10].mean(axis=1) < final - 0.5).all(), r.returns[:, :10].mean(axis=1)
    assert (r.outcomes[:, :10] != OUTCOME_SUCCESS).mean() > 0.5
    assert r.summary["fraction_learners_ever_success"] == 1.0
    assert r.summary["final_mean_return"] == pytest.approx(r.returns[:, -12:].mean(), abs=1e-5)


# -- 2. determinism ----------------------------------------------------------------------------------
def test_same_config_and_seed_is_deterministic(trained):
    a, b = trained("small"), trained("small-again")
    assert same(a, b)
    assert np.array_equal(a.env_steps, b.env_steps)
    assert (a.dir / "returns.csv").read_text() == (b.dir / "returns.csv").read_text()
    # the two learners differ from each other (different keys), so equality is not trivial
    assert not np.array_equal(a.returns[0], a.returns[1])


# -- 3. the two schedules agree -------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", ["s8-async", "s8-async-1slot", "s8-async-2x2", "s8-async-mb"])
def test_per_step_schedule_with_bounded_slots_matches_sync(trained, name):
    s, a = trained("s8-sync"), trained(name)
    if "slots" in a.extra:  # the bound on decisions per step was really hit: learners had to wait
        assert a.extra["batch"] == 8 and a.extra["slots"] == (2 if name == "s8-async" else 4)
        assert a.extra["contended_steps"] > 0 and a.extra["max_waiting"] > a.extra["slots"], a.extra
    for k in ("returns", "lengths", "outcomes"):
        np.testing.assert_array_equal(getattr(a, k), getattr(s, k), err_msg=k)
    np.testing.assert_array_equal(a.env_steps, s.env_steps)
    assert yaml.safe_load((a.dir / "config.yaml").read_text())["loop"]["sync_actions"] is False


# -- 4. a learner does not depend on its batch -------------------------------------------------------
@pytest.mark.slow
def test_learner_history_does_not_depend_on_batch_size(trained):
    two, eight = trained("small"), trained("s8-sync")
    assert eight.returns.shape == (8, 20) and two.returns.shape == (2, 20)
    assert same(eight, two, slice(0, 2))
    np.testing.assert_array_equal(eight.env_steps[:2], two.env_steps)


# -- 5. episode bookkeeping and the run folder -------------------------------------------------------
def read_table(path: Path, dtype=float):
    lines = path.read_text().strip().splitlines()
    header = lines[0].split(",")
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    return header, data[:, 0], data[:, 1:].astype(dtype)


@pytest.mark.slow
def test_episode_tables_and_summary(trained):
    r = trained("learn-wfdcob")
    E, S = 120, 5
    tables = {}
    for name, dtype in (("returns", float), ("lengths", int), ("outcomes", int)):
        header, episodes, values = read_table(r.dir / f"{name}.csv", dtype)
        assert header == ["episode"] + [f"learner{s}" for s in range(S)], name
        np.testing.assert_array_equal(episodes, np.arange(1, E + 1))
        assert values.shape == (E, S), name
        tables[name] = values
    np.testing.assert_allclose(tables["returns"], r.returns.T, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(tables["lengths"], r.lengths.T)
    np.testing.assert_array_equal(tables["outcomes"], r.outcomes.T)

    max_steps = 10000  # 100 s time limit / 0.01 s control step
    assert (r.lengths >= 1).all() and (r.lengths <= max_steps).all()
    assert np.isin(r.outcomes, [OUTCOME_TIMEOUT, OUTCOME_SUCCESS, OUTCOME_FAILURE]).all()
    assert (r.lengths[r.outcomes == OUTCOME_TIMEOUT] == max_steps).all()
    # every control step belongs to exactly one logged episode
    np.testing.assert_array_equal(r.lengths.sum(axis=1), r.env_steps)
    s = r.summary
    assert s["env_steps"] == int(r.lengths.sum())
    assert s["episodes"] == E and s["learners"] == S
    for key in ("final_mean_return", "fraction_learners_ever_success", "compile_s", "env_steps_per_s"):
        assert isinstance(s[key], (int, float)) and math.isfinite(s[key]), key
    assert s["compile_s"] >= 0 and s["env_steps_per_s"] > 0
    tail = s["final_window"]
    assert s["final_mean_return"] == pytest.approx(r.returns[:, -tail:].mean(), abs=1e-5)
    assert s["fraction_learners_ever_success"] == pytest.approx((r.outcomes == OUTCOME_SUCCESS).any(axis=1).mean())
    for fig in ("curve.png", "map.png"):
        data = (r.dir / fig).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000, fig
    cfg = yaml.safe_load((r.dir / "config.yaml").read_text())
    assert cfg["seeds"] == S and cfg["episodes"] == E and cfg["method"]["name"] == "wfdcob"
    assert ngnet.load_dat(r.dir / "bf.dat").mu.shape == (64, 2)
    assert len((r.dir / "learners.csv").read_text().strip().splitlines()) == S + 1


# -- 6. reference semantics options ------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("option", OPTIONS)
def test_semantics_option_runs_and_changes_results(trained, option):
    base, opt = trained("small"), trained(f"opt-{option}")
    assert opt.extra["error"] is None
    assert np.isfinite(opt.returns).all() and (opt.lengths >= 1).all()
    assert not np.array_equal(opt.returns, base.returns)
    assert yaml.safe_load((opt.dir / "config.yaml").read_text())["loop"][option] is True
    np.testing.assert_array_equal(opt.lengths.sum(axis=1), opt.env_steps)


# -- 7. non-finite updates ---------------------------------------------------------------------------
def test_nonfinite_update_raises_naming_learner_and_episode(trained):
    r = trained("nan")
    msg = r.extra["error"]
    assert msg is not None, "Run.train did not raise NonFiniteError"
    m = re.search(r"learner (\d+)\b.*non-finite.*episode (\d+)", msg)
    assert m, msg
    assert m.group(1) == "0" and m.group(2) == "1", msg  # learner 0 diverges in its first episode
    assert str(r.dir) in msg
    assert (r.dir / "returns.csv").exists() and (r.dir / "summary.json").exists()
    assert r.summary["learners"] == 2
    assert "\n" not in msg


@pytest.mark.slow
def test_nonfinite_update_cli_exit_code(tmp_path, xla_cache):
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAX_COMPILATION_CACHE_DIR=str(xla_cache),
               JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")
    p = subprocess.run([sys.executable, str(REPO / "scripts" / "train.py"), *SMALL, DIVERGE,
                        "progress=false", f"out={tmp_path}", "name=nanrun"], capture_output=True, text=True, env=env,
                       cwd=REPO, timeout=300)
    assert p.returncode == 3, (p.returncode, p.stderr[-6000:])
    errors = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("error: "), p.stderr
    assert "non-finite" in errors[0] and "learner 0" in errors[0] and "episode 1" in errors[0], errors[0]
    assert (tmp_path / "nanrun" / "returns.csv").exists() and (tmp_path / "nanrun" / "summary.json").exists()


# -- 8. the gradient of eq. (1d) is the one of the choice ------------------------------------------------
def np_wirefit_grad(theta, U, phi, u, C, eps):
    """Float64 Q(x,u) of eqs. (2)-(3) and its gradient w.r.t. (θ_i, U_i) by the chain rule through
    D_i = ||u − U_i||² + C (max_i' q_i' − q_i) + ε (the max differentiated as the selected unit)."""
    q = theta @ phi
    m = int(np.argmax(q))
    D = ((u[None] - U) ** 2).sum(1) + C * (q[m] - q) + eps
    S = (1 / D).sum()
    Q = (q / D).sum() / S
    dQ_dD = -(q - Q) / D**2 / S  # ∂Q/∂D_i
    dq = 1 / D / S - C * dQ_dD  # direct term and ∂D_j/∂q_j = −C
    dq[m] += C * dQ_dD.sum()  # ∂D_i/∂q_m = +C for every i
    return Q, np.outer(dq, phi), dQ_dD[:, None] * (-2.0) * (u[None] - U)


def np_project(U, aset):
    """Eq. (13) in L2 (the reference's MAVFWireFittingDCOB) and the interval clamp, float64."""
    U = U.copy()
    r = np.tile(np.asarray(aset.interval_ranges, np.float64), (aset.net.size, 1))
    U[:, 0] = np.clip(U[:, 0], r[:, 0], r[:, 1])
    c = np.repeat(np.asarray(aset.centres_q, np.float64), len(aset.interval_ranges), axis=0)
    radius = aset.Fn * np.repeat(np.asarray(aset.dn, np.float64), len(aset.interval_ranges))
    d = U[:, 1:] - c
    dist = np.sqrt((d**2).sum(1))
    U[:, 1:] = c + d * np.where(dist > radius, radius / np.maximum(dist, 1e-300), 1.0)[:, None]
    return U


@pytest.mark.slow
def test_select_before_update_uses_the_gradient_of_the_choice():
    """``loop.select_before_update`` (the reference's order): a' is chosen at x' with the parameters
    P0 before the update, and the next update must use ∇_θ Q(x', a') of P0, as the reference's
    ``old_grad`` (computed at selection): in particular the chosen wire's ∂Q/∂U_i is 0 since a' = U_i
    of P0. (Recomputing it at update time with the updated U mixed a' = U_i(P0) with U_i(P1) ≠ U_i(P0),
    a spurious self-term.) Two decisions of one learner against a float64 numpy re-derivation."""
    from wfjax.cli import config as config_mod
    from wfjax.envs.base import EpisodeFlags
    from wfjax.train.trainer import Trainer
    from wfjax.core.wirefit import Wires

    cfg = compose(["method=wfdcob", "loop.select_before_update=true", "method.grad_clip=100",
                   "method.project_norm=l2", "learner.tau0=0.1", "seeds=1", "episodes=5"])
    c = config_mod.build(cfg)
    env, aset, lcfg, loop = c.env, c.aset, c.learner, c.loop
    tr = Trainer(env, aset, lcfg, loop)
    L, _ = tr.init_learner(jax.random.PRNGKey(3))
    rng = np.random.default_rng(0)
    W, K = aset.n_choices, aset.net.size
    P0 = Wires(np.asarray(rng.normal(0, 0.3, (W, K)), np.float32), L.agent.params.U)
    trace = Wires(np.asarray(rng.normal(0, 0.05, (W, K)), np.float32),
                  np.asarray(rng.normal(0, 0.02, (W, 3)) * [0, 1, 1], np.float32))  # moves the targets
    flags = EpisodeFlags(terminal=np.bool_(False), outcome=np.int32(0), invalid=np.bool_(False))
    x1, x2 = np.array([-0.6, 0.2], np.float32), np.array([-0.5, 0.25], np.float32)
    L = L.replace(agent=L.agent.replace(params=P0, trace=trace), x=x1,
                  action=L.action.replace(R=np.float32(-0.05), waiting=np.bool_(True)))
    L1 = jax.jit(tr.decide)(L, flags).learner
    i1, u1 = int(L1.choice.i), np.asarray(L1.choice.u, np.float64)
    th0, U0 = np.asarray(P0.theta, np.float64), np.asarray(P0.U, np.float64)
    np.testing.assert_array_equal(u1, U0[i1])  # chosen with P0
    assert not np.allclose(np.asarray(L1.params.U), U0, atol=1e-6)  # the first update moved U
    phi1 = np.asarray(aset.features(x1), np.float64)
    Q1, g_th, g_U = np_wirefit_grad(th0, U0, phi1, u1, aset.C, aset.eps)
    assert np.abs(g_U[i1]).max() == 0.0
    np.testing.assert_allclose(np.asarray(L1.choice.g_dq)[:, None] * phi1[None], g_th, rtol=2e-4, atol=1e-7)
    np.testing.assert_allclose(np.asarray(L1.choice.g_rest), g_U, rtol=2e-4, atol=1e-8)
    assert float(L1.choice.q) == pytest.approx(Q1, rel=1e-5)
    # the second update, by hand: θ2 = project(P1 + α (e Tr1 + e' ∇Q)) with the stored Q, V, ∇Q
    L1 = L1.replace(x=x2, action=L1.action.replace(R=np.float32(-0.04), waiting=np.bool_(True)))
    L2 = jax.jit(tr.decide)(L1, flags).learner
    th1, U1 = np.asarray(L1.params.theta, np.float64), np.asarray(L1.params.U, np.float64)
    v_next = (th1 @ np.asarray(aset.features(x2), np.float64)).max()
    v1 = (th0 @ phi1).max()
    target = -0.04 + 0.9 * v_next
    e, e_p = target - v1, target - Q1
    norm = math.sqrt((g_th**2).sum() + (g_U**2).sum())
    s = min(1.0, 100.0 / norm)
    alpha = 0.7  # episode 0
    tr1 = L1.agent.trace
    th2 = th1 + alpha * (e * np.asarray(tr1.theta, np.float64) + e_p * s * g_th)
    U2 = np_project(U1 + alpha * (e * np.asarray(tr1.U, np.float64) + e_p * s * g_U), aset)
    np.testing.assert_allclose(np.asarray(L2.params.theta), th2, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(L2.params.U), U2, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("G", [1, 3, UNROLLED_SLOTS, UNROLLED_SLOTS + 1])
@pytest.mark.parametrize("row", [(3, 2), (UNROLLED_ROW_BYTES // 4 // 64 + 1, 64)])
def test_slot_moves_take_and_put_the_rows_of_the_slots(G, row):
    """Both ways of moving decision slots (unrolled row copies for large rows up to UNROLLED_SLOTS
    slots, else one gather / scatter) take rows ``idx`` in slot order and put them back there,
    nothing else moved."""
    rng = np.random.default_rng(G)
    B = G + 7
    a = rng.normal(size=(B, *row)).astype(np.float32)
    idx = rng.permutation(B)[:G].astype(np.int32)
    v = rng.normal(size=(G, *row)).astype(np.float32)
    take, put = jax.jit(lambda a, i: slot_moves(i, G)[0](a)), jax.jit(lambda a, i, v: slot_moves(i, G)[1](a, v))
    np.testing.assert_array_equal(np.asarray(take(a, idx)), a[idx])
    expect = a.copy()
    expect[idx] = v
    np.testing.assert_array_equal(np.asarray(put(a, idx, v)), expect)


@pytest.mark.slow
@pytest.mark.parametrize("sync", [True, False])
def test_a_chunk_stops_once_every_learner_is_done(sync):
    """A chunk is a loop bounded by its iterations that stops as soon as no learner is active: with
    the largest count it ends after n iterations, n - 1 leave a learner active, and its carry equals
    that of n + 5 plain iterations (``lax.scan`` of ``Trainer.iteration``): a finished learner (and a
    padding one) is a fixed point, so stopping early changes nothing."""
    from wfjax.cli import config as config_mod
    from wfjax.train.trainer import CHUNK_MAX, Trainer, bounded_loop

    c = config_mod.build(compose(["method=wfdcob", "seeds=3", "episodes=3", f"loop.sync_actions={str(sync).lower()}"]))
    tr = Trainer(c.env, c.aset, c.learner, c.loop)
    carry = jax.vmap(tr.init_learner, in_axes=(0, None, 0))(jax.random.split(jax.random.PRNGKey(1), 4), None,
                                                            np.array([False, False, False, True]))
    loop = jax.jit(lambda c, k: bounded_loop(tr.iteration, tr.busy, c, k))
    full, n = loop(carry, CHUNK_MAX)
    n = int(n)
    assert 3 <= n < 100_000 and not tr.busy(full)
    assert np.asarray(full.learners.episode).tolist() == [3, 3, 3, 3]
    part, m = loop(carry, n - 1)
    assert int(m) == n - 1 and tr.busy(part)
    plain = jax.jit(lambda c: jax.lax.scan(lambda c, _: (tr.iteration(c), None), c, None, length=n + 5)[0])(carry)
    assert jax.tree.structure(full) == jax.tree.structure(plain)
    for a, b in zip(jax.tree.leaves(full), jax.tree.leaves(plain)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="1 to 2147483647"):
        tr.run_chunk(carry, CHUNK_MAX + 1)
