"""The navigation maze (§V-A): walls, sliding, wind, goal, exit, step cost, time limit, command checks.
Wall crossings are checked with an independent float64 segment-intersection routine."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wfjax.envs.base import OUTCOME_FAILURE, OUTCOME_RUNNING, OUTCOME_SUCCESS, OUTCOME_TIMEOUT
from wfjax.envs.nav import WALLS, Navigation, wind

ENV = Navigation()
NO_WALLS = Navigation(walls=False)
MOVE = jax.jit(ENV.move)
MOVE_FREE = jax.jit(NO_WALLS.move)
STEP = jax.jit(ENV.step)
W64 = np.asarray(WALLS, np.float64)


def _cross(o, d, r):
    return (d[0] - o[0]) * (r[1] - o[1]) - (d[1] - o[1]) * (r[0] - o[0])


def properly_crosses(p, q, a, b, tol=1e-6):
    """Segment p→q passes strictly through the interior of wall a–b (float64, with a margin ``tol``
    on the signed distances so that float32 rounding at a touch does not count)."""
    p, q, a, b = (np.asarray(v, np.float64) for v in (p, q, a, b))
    lm, lw = np.linalg.norm(q - p), np.linalg.norm(b - a)
    if lm < 1e-12:
        return False
    dp, dq = _cross(a, b, p) / lw, _cross(a, b, q) / lw
    da, db = _cross(p, q, a) / lm, _cross(p, q, b) / lm
    return dp * dq < 0 and da * db < 0 and min(abs(dp), abs(dq)) > tol and min(abs(da), abs(db)) > tol


def crossed_walls(p, q):
    return [w for w in range(len(W64)) if properly_crosses(p, q, W64[w, :2], W64[w, 2:])]


def test_independent_intersection_routine():
    a, b = np.array([0.0, -1.0]), np.array([0.0, 1.0])
    assert properly_crosses([-0.1, 0.0], [0.1, 0.3], a, b)
    assert not properly_crosses([-0.1, 0.0], [-0.01, 0.3], a, b)
    assert not properly_crosses([-0.1, 1.5], [0.1, 1.5], a, b)  # beyond the wall's end
    assert not properly_crosses([-0.1, 0.0], [0.0, 0.0], a, b)  # touching only
    # sanity: an unconstrained move through wall 6 (x = 0.1) is detected
    assert crossed_walls([0.08, -0.2], [0.12, -0.2]) == [6]


# ----------------------------------------------------------------------------------------------
# Walls


@st.composite
def positions(draw):
    if draw(st.booleans()):
        return np.array([draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))])
    w = W64[draw(st.integers(0, len(W64) - 1))]
    a, b = w[:2], w[2:]
    t = draw(st.floats(-0.05, 1.05))
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    off = draw(st.floats(-0.06, 0.06))
    return a + t * (b - a) + off * n


@given(pos=positions(), ang=st.floats(0.0, 2 * math.pi), mag=st.floats(0.0, 0.5))
@settings(max_examples=100, deadline=None)
def test_walls_never_crossed_single_move(pos, ang, mag):
    pos32 = jnp.asarray(pos, jnp.float32)
    u = jnp.asarray([mag * math.cos(ang), mag * math.sin(ang)], jnp.float32)
    new, u_cap = MOVE(pos32, u)
    p0, p1 = np.asarray(pos32, np.float64), np.asarray(new, np.float64)
    assert crossed_walls(p0, p1) == [], (p0, p1)
    assert np.linalg.norm(np.asarray(u_cap, np.float64)) <= 0.03 * (1 + 1e-5)


def _on_a_wall_line(p, q):
    """Both ends on (within 1e-9 of) the infinite line of some wall: the collinear case of the bug
    below (in float32 the products of two tiny cross products underflow to 0 as well)."""
    def dist(w, x):
        return abs(_cross(w[:2], w[2:], x)) / np.linalg.norm(w[2:] - w[:2])

    return any(dist(w, p) < 1e-9 and dist(w, q) < 1e-9 for w in W64)


@given(pos=positions(), ang=st.floats(0.0, 2 * math.pi), mag=st.floats(0.0, 0.5))
@settings(max_examples=100, deadline=None)
def test_moves_clear_of_walls_are_unchanged(pos, ang, mag):
    """Away from every wall the walls have no effect: the move is exactly capped u + wind."""
    pos32 = jnp.asarray(pos, jnp.float32)
    u = jnp.asarray([mag * math.cos(ang), mag * math.sin(ang)], jnp.float32)
    new, _ = MOVE(pos32, u)
    free, _ = MOVE_FREE(pos32, u)
    p0, pf = np.asarray(pos32, np.float64), np.asarray(free, np.float64)
    if _on_a_wall_line(p0, pf):
        return  # see test_move_along_a_wall_line_is_not_blocked
    if min(_seg_dist(p0, pf, w[:2], w[2:]) for w in W64) > 1e-4:
        np.testing.assert_allclose(np.asarray(new, np.float64), pf, atol=1e-7)


@pytest.mark.parametrize("pos,u,expected", [
    ((0.25, 0.0), (0.02, 0.0), (0.27, 0.0)),  # on y = 0 (line of wall 1), far from it, no wind
    ((1.0, 0.0), (0.0, 0.0), (1.08, 0.0)),  # the 0.08 wind along y = 0 must push it out of the map
    ((-0.1, -0.3), (0.0, -0.02), (-0.1, -0.32)),  # on x = -0.1 (line of wall 4, which ends at y = -0.15)
    ((0.0, 9e-33), (0.5, 0.0), (0.03, 9e-33)),  # 9e-33 off y = 0: the side products underflow to 0
])
def test_move_along_a_wall_line_is_not_blocked(pos, u, expected):
    new, _ = MOVE(jnp.asarray(pos, jnp.float32), jnp.asarray(u, jnp.float32))
    np.testing.assert_allclose(np.asarray(new), expected, atol=1e-6)


def _pt_seg(x, a, b):
    ab = b - a
    t = 0.0 if ab @ ab == 0 else float(np.clip((x - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(x - (a + t * ab)))


def _seg_dist(p, q, a, b):
    """Exact distance between segments p-q and a-b (0 when they intersect or touch)."""
    if (_cross(a, b, p) * _cross(a, b, q) < 0) and (_cross(p, q, a) * _cross(p, q, b) < 0):
        return 0.0
    return min(_pt_seg(p, a, b), _pt_seg(q, a, b), _pt_seg(a, p, q), _pt_seg(b, p, q))


@jax.jit
def _walk(pos0, us):
    def body(p, u):
        p1, _ = ENV.move(p, u)
        return p1, p1

    return jax.lax.scan(body, pos0, us)[1]


@given(seed=st.integers(0, 2**31 - 1))
@settings(max_examples=15, deadline=None)
def test_walls_never_crossed_random_walk(seed):
    """300-step random walks (with the wind) from the start and from random points."""
    rng = np.random.default_rng(seed)
    starts = [np.array([-0.8, 0.1]), rng.uniform(-0.9, 0.9, 2)]
    for s in starts:
        ang = rng.uniform(0, 2 * np.pi, 300)
        mag = rng.choice([0.01, 0.03, 0.2], 300)
        us = np.stack([mag * np.cos(ang), mag * np.sin(ang)], 1).astype(np.float32)
        path = np.concatenate([s[None].astype(np.float32), np.asarray(_walk(jnp.asarray(s, jnp.float32),
                                                                           jnp.asarray(us)))])
        path = path.astype(np.float64)
        for j in range(300):
            assert crossed_walls(path[j], path[j + 1]) == [], (j, path[j], path[j + 1])


def test_sliding_along_vertical_wall():
    pos = jnp.array([0.08, -0.2])  # left of wall 6 (x = 0.1), r < 0.5: no wind
    u = jnp.array([0.025, 0.015])
    state = ENV.reset(jax.random.PRNGKey(0)).replace(pos=pos)
    s1, r, done, obs = STEP(state, pos + u)
    np.testing.assert_allclose(np.asarray(s1.pos), [0.08, -0.185], atol=1e-6)  # parallel part kept
    np.testing.assert_allclose(np.asarray(obs), np.asarray(s1.pos))
    assert float(r) == pytest.approx(-25 * (0.025**2 + 0.015**2) * 0.01, rel=1e-4)
    assert not bool(done)


def test_sliding_along_diagonal_wall():
    a, b = W64[3, :2], W64[3, 2:]  # (-0.5, -0.5) -> (-0.1, -0.15)
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    pos = (a + b) / 2 - 0.01 * n
    assert np.linalg.norm(pos) < 0.5  # no wind here
    u = 0.025 * n + 0.01 * d  # into the wall, with a parallel component
    new, _ = MOVE(jnp.asarray(pos, jnp.float32), jnp.asarray(u, jnp.float32))
    np.testing.assert_allclose(np.asarray(new, np.float64), pos + 0.01 * d, atol=2e-6)


def test_move_into_corner_is_cancelled():
    """Inside the corner of walls 1 (y = 0) and 2 (x = -0.4): sliding along one would cross the other."""
    pos = jnp.array([-0.41, 0.01])
    new, _ = MOVE(pos, jnp.array([0.02, -0.02]))
    np.testing.assert_allclose(np.asarray(new), np.asarray(pos), atol=1e-7)


# ----------------------------------------------------------------------------------------------
# Wind


@pytest.mark.parametrize("r,mag", [(0.0, 0.0), (0.3, 0.0), (0.4999, 0.0), (0.5001, 0.01), (0.7, 0.01),
                                   (0.9999, 0.01), (1.0001, 0.08), (1.2, 0.08), (1.4, 0.08)])
def test_wind_magnitude_and_direction(r, mag):
    for ang in np.linspace(0.1, 2 * np.pi, 7, endpoint=False):
        pos = np.array([r * math.cos(ang), r * math.sin(ang)])
        w = np.asarray(wind(jnp.asarray(pos, jnp.float32)), np.float64)
        assert np.linalg.norm(w) == pytest.approx(mag, abs=1e-7)
        if mag > 0:
            assert np.dot(w, pos) > 0 and abs(_cross(np.zeros(2), pos, w)) < 1e-7  # radial, outward
        # through the env (no walls, no control): the displacement is the wind
        if r > 0:
            new, _ = MOVE_FREE(jnp.asarray(pos, jnp.float32), jnp.zeros(2))
            np.testing.assert_allclose(np.asarray(new, np.float64) - pos, w, atol=2e-7)


# ----------------------------------------------------------------------------------------------
# Rewards and episode ends


def _state_at(pos, **kw):
    return ENV.reset(jax.random.PRNGKey(0)).replace(pos=jnp.asarray(pos, jnp.float32), **kw)


def test_reset():
    s = ENV.reset(jax.random.PRNGKey(0))
    np.testing.assert_allclose(np.asarray(s.pos), [-0.8, 0.1])
    assert int(s.t) == 0 and int(s.outcome) == OUTCOME_RUNNING and not bool(s.terminal)
    np.testing.assert_array_equal(ENV.cp_matrix, np.eye(2))
    np.testing.assert_array_equal(ENV.cd_matrix, np.zeros((2, 2)))
    np.testing.assert_allclose(np.asarray(ENV.observe(s)), [-0.8, 0.1])


def test_goal_reward_once_and_success():
    s = _state_at([0.75, 0.17])
    s1, r, done, _ = STEP(s, jnp.array([0.75, 0.0]))  # u = (0, -0.17), capped to (0, -0.03)
    p = np.array([0.75, 0.17])
    expected = p + np.array([0.0, -0.03]) + 0.01 * p / np.linalg.norm(p)
    np.testing.assert_allclose(np.asarray(s1.pos), expected, atol=1e-6)
    assert np.linalg.norm(expected - np.array([0.75, 0.0])) < 0.15
    assert float(r) == pytest.approx(1.0 - 25 * 0.03**2 * 0.01, abs=1e-6)
    assert bool(done) and bool(s1.terminal) and int(s1.outcome) == OUTCOME_SUCCESS
    # staying in the goal: no second +1
    s2, r2, done2, _ = STEP(s1, s1.pos)
    assert float(r2) == pytest.approx(0.0, abs=1e-7)
    assert bool(done2) and bool(s2.terminal) and int(s2.outcome) == OUTCOME_SUCCESS


def test_goal_boundary_is_strict():
    # just outside the goal disc after the move: no reward, still running
    s = _state_at([0.75, 0.35])
    s1, r, done, _ = STEP(s, s.pos)  # u = 0: wind only, 0.01 outward
    assert np.linalg.norm(np.asarray(s1.pos) - np.array([0.75, 0.0])) > 0.15
    assert float(r) == pytest.approx(0.0, abs=1e-7) and not bool(done)


def test_leaving_the_map_penalty_once_and_failure():
    s = _state_at([0.99, 0.5])  # r > 1: the 0.08 wind pushes it out
    s1, r, done, _ = STEP(s, s.pos)
    assert np.any(np.abs(np.asarray(s1.pos)) > 1.0)
    assert float(r) == pytest.approx(-0.5, abs=1e-7)
    assert bool(done) and bool(s1.terminal) and int(s1.outcome) == OUTCOME_FAILURE
    s2, r2, done2, _ = STEP(s1, s1.pos)
    assert float(r2) == pytest.approx(0.0, abs=1e-7)  # paid once
    assert bool(done2) and int(s2.outcome) == OUTCOME_FAILURE


@pytest.mark.parametrize("u,cost_u", [((0.012, -0.016), 0.02), ((0.06, 0.08), 0.03), ((0.0, 0.0), 0.0),
                                      ((-0.3, 0.0), 0.03)])
def test_step_cost_with_capped_control(u, cost_u):
    pos = np.array([0.25, -0.2])  # between walls 6 and 7, r < 0.5: no wind, no wall within reach
    s = _state_at(pos)
    s1, r, done, _ = STEP(s, jnp.asarray(pos + np.array(u), jnp.float32))
    assert float(r) == pytest.approx(-25 * cost_u**2 * 0.01, rel=1e-4, abs=1e-10)
    du = np.array(u) if np.linalg.norm(u) <= 0.03 else np.array(u) / np.linalg.norm(u) * 0.03
    np.testing.assert_allclose(np.asarray(s1.pos), pos + du, atol=1e-6)
    assert not bool(done) and int(s1.outcome) == OUTCOME_RUNNING and int(s1.t) == 1


def test_time_limit_timeout_not_terminal():
    assert ENV.max_steps == 10000
    s = _state_at([0.25, -0.2], t=jnp.int32(9998))
    s1, _, done, _ = STEP(s, s.pos)
    assert not bool(done) and int(s1.outcome) == OUTCOME_RUNNING
    s2, _, done2, _ = STEP(s1, s1.pos)
    assert int(s2.t) == 10000
    assert bool(done2) and int(s2.outcome) == OUTCOME_TIMEOUT and not bool(s2.terminal)


def test_bad_command_shape_raises():
    s = ENV.reset(jax.random.PRNGKey(0))
    with pytest.raises(ValueError):
        ENV.step(s, jnp.zeros(3))
    with pytest.raises(ValueError):
        ENV.step(s, jnp.zeros((2, 1)))
    with pytest.raises(ValueError):
        ENV.step(s, jnp.zeros(2, jnp.int32))
