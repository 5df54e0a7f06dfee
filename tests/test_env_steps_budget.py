"""``env_steps=S``: a budget of control steps per learner. Each learner stops once it has taken S
control steps; the budget only ends training, so every episode it recorded equals the same episode
of a run without the budget (same seed), and the logs are ragged (each learner its own episodes)."""

from __future__ import annotations

import numpy as np
import pytest

import wfjax
from wfjax.cli.config import ConfigError

TINY = dict(seeds=3, seed=5, progress=False)
BUDGET = 2500


@pytest.fixture(scope="module")
def runs():
    budget = wfjax.train(episodes=400, env_steps=BUDGET, **TINY)
    free = wfjax.train(episodes=400, **TINY)
    return budget, free


def test_every_learner_stops_at_its_budget_within_one_action(runs):
    budget, _ = runs
    taken = np.asarray(budget.summary["env_steps_per_learner"])
    recorded = np.nansum(np.where(np.isnan(budget.returns), 0, budget.lengths), axis=0)
    assert (taken >= BUDGET).all()
    # the maze's actions are synchronous: the last one runs to its end, at most its trajectory's steps
    assert (taken - BUDGET < 200).all(), taken
    # the recorded episodes hold the steps taken, less those of the unfinished last episode
    assert (recorded <= taken).all() and (recorded > BUDGET - 2000).all(), (recorded, taken)


def test_the_budget_ends_training_and_changes_no_episode(runs):
    budget, free = runs
    counts = budget.summary["episodes_completed_per_learner"]
    assert len(set(counts)) > 1 or counts[0] < 400  # the budget, not episodes=, ended the run
    for s, n in enumerate(counts):
        assert n >= 1
        np.testing.assert_array_equal(budget.returns[:n, s], free.returns[:n, s])
        np.testing.assert_array_equal(budget.lengths[:n, s], free.lengths[:n, s])
        assert np.isnan(budget.returns[n:, s]).all()
        # the unrecorded next episode had begun: its steps were taken within the budget's overshoot
        assert free.lengths[: n + 1, s].sum() >= budget.summary["env_steps_per_learner"][s]


def test_no_budget_leaves_the_config_as_before():
    assert "env_steps" not in wfjax.spec(**TINY).resolved
    assert wfjax.spec(env_steps=100, **TINY).resolved["env_steps"] == 100


@pytest.mark.parametrize("bad", [0, -5, 2**31])
def test_a_bad_budget_is_a_one_line_error(bad):
    with pytest.raises(ConfigError, match=r"^env_steps must be 1 to \d+ \(int32 step counters\) or null, got"):
        wfjax.spec(env_steps=bad, **TINY)
