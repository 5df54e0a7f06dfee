"""Summaries of per-episode logs (returns, lengths, outcomes: arrays of shape (learners, episodes))."""

from __future__ import annotations

import numpy as np

from ..envs.base import OUTCOME_INVALID, OUTCOME_SUCCESS


def first_all_success(outcomes: np.ndarray) -> int | None:
    """First episode (1-based) in which every learner reached the goal, or None."""
    ok = np.all(outcomes == OUTCOME_SUCCESS, axis=0)
    return int(np.argmax(ok)) + 1 if ok.any() else None


def all_reached_once(outcomes: np.ndarray) -> int | None:
    """Episodes until every learner had reached the goal at least once (1-based), or None."""
    hit = outcomes == OUTCOME_SUCCESS
    if not hit.any(axis=1).all():
        return None
    return int(np.argmax(hit, axis=1).max()) + 1


def window_table(outcomes: np.ndarray, returns: np.ndarray, window: int) -> list[dict]:
    """Per window of episodes: success fraction over (learner, episode) pairs, fraction of learners
    with at least one success, and the mean return."""
    rows = []
    E = outcomes.shape[1]
    for s in range(0, E, window):
        o, r = outcomes[:, s:s + window], returns[:, s:s + window]
        hit = o == OUTCOME_SUCCESS
        rows.append({"episodes": [s + 1, min(s + window, E)], "success_fraction": float(hit.mean()),
                     "learners_with_success": float(hit.any(axis=1).mean()), "mean_return": float(r.mean())})
    return rows


def summarize(returns: np.ndarray, lengths: np.ndarray, outcomes: np.ndarray, tail: int | None = None) -> dict:
    """The run summary: converged return (mean over learners of the last ``tail`` episodes, default
    10% of the run), success statistics and invalid (NaN) episodes."""
    E = returns.shape[1]
    tail = tail or max(1, E // 10)
    invalid = np.argwhere(outcomes == OUTCOME_INVALID)
    return {
        "episodes": int(E),
        "learners": int(returns.shape[0]),
        "final_mean_return": float(returns[:, -tail:].mean()),
        "final_return_per_learner": returns[:, -tail:].mean(axis=1).round(6).tolist(),
        "final_window": int(tail),
        "final_mean_length": float(lengths[:, -tail:].mean()),
        "fraction_learners_ever_success": float((outcomes == OUTCOME_SUCCESS).any(axis=1).mean()),
        "episodes_until_all_reached_goal_once": all_reached_once(outcomes),
        "first_episode_all_success": first_all_success(outcomes),
        "success_by_window": window_table(outcomes, returns, max(1, E // 20)),
        "invalid_episodes": [{"learner": int(s), "episode": int(e) + 1} for s, e in invalid[:100]],
    }
