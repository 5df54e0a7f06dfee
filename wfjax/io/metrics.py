"""Summaries of per-episode logs (returns, lengths, outcomes: arrays of shape (learners, episodes))."""

from __future__ import annotations

import numpy as np

from ..envs.base import OUTCOME_FAILURE, OUTCOME_INVALID, OUTCOME_SUCCESS, OUTCOME_TIMEOUT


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


def outcome_window_table(outcomes: np.ndarray, returns: np.ndarray, window: int) -> list[dict]:
    """Per window of episodes, for a task without a goal state: the mean return and the fractions of
    (learner, episode) pairs ended by the time limit and by a failure state."""
    rows = []
    E = outcomes.shape[1]
    for s in range(0, E, window):
        o, r = outcomes[:, s:s + window], returns[:, s:s + window]
        rows.append({"episodes": [s + 1, min(s + window, E)], "mean_return": float(r.mean()),
                     "timeout_fraction": float((o == OUTCOME_TIMEOUT).mean()),
                     "failure_fraction": float((o == OUTCOME_FAILURE).mean())})
    return rows


def term_summary(terms: np.ndarray, names: tuple[str, ...], tail: int) -> dict:
    """summary.json's reward-term entries: per term, its episode sum averaged over the learners and
    the first and the last ``tail`` episodes of ``terms`` (learners, episodes, T), next to the
    return's ``final_mean_return`` (the terms add up to the return). Episodes without term sums
    (NaN: logged before the records kept them) are left out of the means and counted in
    ``episodes_without_terms``; a mean over none is null."""
    def means(window: np.ndarray) -> dict:
        ok = np.isfinite(window).all(axis=-1)
        return {n: float(window[..., k][ok].mean()) if ok.any() else None for k, n in enumerate(names)}

    return {"reward_terms": list(names),
            "first_mean_terms": means(terms[:, :tail]),
            "final_mean_terms": means(terms[:, -tail:]),
            "episodes_without_terms": int((~np.isfinite(terms).all(axis=-1)).sum())}


def summarize(returns: np.ndarray, lengths: np.ndarray, outcomes: np.ndarray, tail: int | None = None,
              goal: bool = True) -> dict:
    """The run summary: converged return (mean over learners of the last ``tail`` episodes, default
    10% of the run), invalid (NaN) episodes and, for a task with a goal state (``goal``), success
    statistics (without one: the outcome fractions per window instead)."""
    E = returns.shape[1]
    tail = tail or max(1, E // 10)
    invalid = np.argwhere(outcomes == OUTCOME_INVALID)
    out = {
        "episodes": int(E),
        "learners": int(returns.shape[0]),
        "final_mean_return": float(returns[:, -tail:].mean()),
        "final_return_per_learner": returns[:, -tail:].mean(axis=1).round(6).tolist(),
        "final_window": int(tail),
        "final_mean_length": float(lengths[:, -tail:].mean()),
    }
    if goal:
        out.update({
            "fraction_learners_ever_success": float((outcomes == OUTCOME_SUCCESS).any(axis=1).mean()),
            "episodes_until_all_reached_goal_once": all_reached_once(outcomes),
            "first_episode_all_success": first_all_success(outcomes),
            "success_by_window": window_table(outcomes, returns, max(1, E // 20))})
    else:
        out["outcomes_by_window"] = outcome_window_table(outcomes, returns, max(1, E // 20))
    out["invalid_episodes"] = [{"learner": int(s), "episode": int(e) + 1} for s, e in invalid[:100]]
    return out
