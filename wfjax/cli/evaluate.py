"""Evaluation of a saved run: load a checkpoint, roll out every learner's greedy policy (eqs. 4-5:
the wire with the largest value) and optionally its Boltzmann policy (eq. 18) at the temperature
the learner had at the checkpoint, τ = τ0·exp(−δτ·N_eps) (floored at τ_min, per learner: a sweep
gives learners different schedules), and report per-learner statistics.

``python scripts/evaluate.py run=<run dir> [step=<chunk>|latest | episode=N] [episodes=10] [boltzmann=true]
[seed=0] [max_steps=N] [video=<learner>] [video_format=gif|mp4] [fps=50]`` prints a per-learner table
and writes ``<run dir>/evaluation.json`` (``evaluation-<step>.json`` when a step is named); on the
maze also ``eval-map[-<step>].png`` (every learner's greedy path on the map, Fig. 2 style); on the
humanoid with ``video=<learner>`` a video and a PNG strip of key frames of that learner's greedy
episode (:mod:`wfjax.io.render`). Errors are one line (``error: ...``, exit code 2).

Checkpoint folders (``checkpoints/<step>``) are numbered by chunk; ``list_checkpoints=true`` prints
each step with the episodes its learners had completed, and ``episode=N`` evaluates the first
checkpoint at or after episode N of the slowest learner.
"""

from __future__ import annotations

import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from ..core.schema import EvalConfig
from ..envs.base import OUTCOME_FAILURE, OUTCOME_NAMES, OUTCOME_SUCCESS
from ..io.checkpoint import CheckpointError


class EvaluationError(CheckpointError):
    """Bad evaluation arguments (one-line message)."""


def parse_args(argv: list[str]) -> EvalConfig:
    """``key=value`` arguments of ``scripts/evaluate.py`` (see the module docstring), in the grammar
    of the training overrides (configs/evaluate.yaml), checked by :class:`EvalConfig`."""
    from .train import compose
    from .config import ConfigError

    try:
        return EvalConfig.from_mapping(compose(argv, config_name="evaluate"))
    except ConfigError as e:
        raise EvaluationError(str(e)) from None


# Host memory an evaluation holds per learner, episode and policy at its peak: the keys, the
# episodes' results, their per-episode lists and evaluation.json's text: a bound above the growth of
# the peak RSS with E (`/usr/bin/time -f %M python scripts/evaluate.py run=R episodes=E max_steps=5`,
# R a `seeds=2 episodes=5` run, at E = 10 and E = 800 000: about 230 B per episode).
BYTES_PER_EPISODE = 250


def check_memory(learners: int, episodes: int, policies: int) -> None:
    """An EvaluationError (one line) when ``episodes`` per learner would not fit in the host's
    available memory (:func:`wfjax.train.batch.host_memory`), before anything is rolled out."""
    from ..train.batch import host_memory

    need, free = learners * episodes * policies * BYTES_PER_EPISODE, host_memory()
    if free is not None and need > free:
        raise EvaluationError(
            f"episodes={episodes} for {learners} learners ({policies} polic{'ies' if policies > 1 else 'y'}) needs "
            f"about {need / 2**30:.1f} GiB of host memory (every episode's return is kept and written), "
            f"{free / 2**30:.1f} GiB is available: use at most {free // (learners * policies * BYTES_PER_EPISODE)} episodes")


# -- roll-outs -------------------------------------------------------------------------------------
def eval_keys(seed: int, n: int, episodes: int) -> jax.Array:
    """Key of (learner s, episode e) = fold_in(fold_in(PRNGKey(seed + 104729), s), e)."""
    base = jax.random.PRNGKey(seed + 104729)
    return jax.vmap(lambda s: jax.vmap(lambda e: jax.random.fold_in(jax.random.fold_in(base, s), e))(
        jnp.arange(episodes)))(jnp.arange(n))


def stats(ret: np.ndarray, steps: np.ndarray, outcome: np.ndarray, goal: bool = True) -> dict:
    """Statistics of one learner's evaluation episodes (the success rate only for a task with a goal state)."""
    out = {"mean_return": float(ret.mean()), "std_return": float(ret.std())}
    if goal:
        out["success_rate"] = float((outcome == OUTCOME_SUCCESS).mean())
    return {**out, "failure_rate": float((outcome == OUTCOME_FAILURE).mean()),
            "mean_length": float(steps.mean()),
            "outcomes": {OUTCOME_NAMES[c]: int((outcome == c).sum()) for c in np.unique(outcome)},
            "returns": [float(r) for r in ret]}


# -- checkpoints by episode ------------------------------------------------------------------------
def list_checkpoints(run_dir) -> list[dict]:
    """Every complete checkpoint of ``run_dir``, oldest first: its step (the folder's number: chunks
    trained), the episodes its learners had completed (slowest, fastest), why it was saved and when."""
    from ..io.checkpoint import Checkpoints

    ckpts = Checkpoints(run_dir, keep=None, create=False)
    rows = []
    for step in ckpts.steps():
        m = ckpts.read_meta(step)
        rows.append({"step": step, "episodes_min": m.get("episodes_min"), "episodes_max": m.get("episodes_max"),
                     "reason": m.get("reason"), "saved": m.get("saved")})
    return rows


def format_checkpoints(run_dir, rows: list[dict]) -> str:
    lines = [f"checkpoints of {run_dir} (step = chunks trained = the folder checkpoints/<step>):",
             f"{'step':>6}  {'episodes (slowest-fastest learner)':<35}  {'reason':<9}  saved"]
    for r in rows:
        lo, hi = r["episodes_min"], r["episodes_max"]
        eps = f"{lo}" if lo == hi else f"{lo}-{hi}"
        lines.append(f"{r['step']:>6}  {eps:<35}  {r['reason'] or '':<9}  {r['saved'] or ''}")
    if not rows:
        lines.append("(none)")
    return "\n".join(lines)


def step_for_episode(run_dir, episode: int) -> int:
    """The first checkpoint whose slowest learner had completed at least ``episode`` episodes (an
    EvaluationError naming the episodes the checkpoints hold when there is none)."""
    rows = list_checkpoints(run_dir)
    for r in rows:
        if r["episodes_min"] is not None and r["episodes_min"] >= episode:
            return r["step"]
    held = ", ".join(f"{r['episodes_min']} (step {r['step']})" for r in rows) or "none"
    raise EvaluationError(f"episode={episode}: no checkpoint of {run_dir} at or after that episode; "
                          f"the checkpoints hold (slowest learner's episodes): {held}")


def _host(tree, n):
    from ..train.sharding import to_host

    return jax.tree.map(lambda a: to_host(a)[:n], tree)


def evaluate(run_dir, write: bool = True, **options) -> dict:
    """Evaluate ``run_dir`` with the :class:`EvalConfig` ``options`` (step None / "latest": the
    latest readable checkpoint); returns the result written to ``evaluation[-<step>].json``."""
    from ..train.rollout import rollouts
    from ..core.learner import decayed
    from .run import Run

    o = EvalConfig(run=str(run_dir), **options)
    step, episodes, boltzmann, seed, max_steps = o.step, o.episodes, o.boltzmann, o.seed, o.max_steps
    pictures, video, video_format, fps = o.pictures, o.video, o.video_format, o.fps

    run = Run.from_dir(run_dir)
    check_memory(run.n, episodes, 2 if boltzmann else 1)
    if o.episode is not None:
        step = step_for_episode(run_dir, o.episode)
    named = step != "latest"
    carry, meta, step = run.restore(int(step) if named else None)
    L = _host(carry[0], run.n)
    table = run.learner_table()
    nav, goal = run.env.capabilities.draws_map, run.env.capabilities.goal_state
    if video is not None and not run.env.capabilities.renders_video:
        raise EvaluationError("video= is for the humanoid tasks; the maze gets eval-map.png")
    if video is not None and video >= run.n:
        raise EvaluationError(f"video={video}: the run has learners 0..{run.n - 1}")
    if video is not None:  # a missing GL backend is a one-line error before anything is compiled
        from ..io.render import gl_backend

        gl_backend()
    keys = eval_keys(seed, run.n, episodes)
    steps_max = int(max_steps or run.env.max_steps)
    result = {"run": str(run.dir), "step": int(step), "checkpoint_reason": meta.get("reason"),
              "task": run.config.task, "method": run.config.method.name,
              "learners": run.n, "eval_episodes": episodes, "eval_seed": seed, "max_steps": steps_max,
              "goal_state": goal, "episodes_trained": [int(e) for e in L.episode], "policies": {}}
    policies = {"greedy": None}
    if boltzmann:
        h = L.agent.hyper
        policies["boltzmann"] = np.asarray(decayed(h.tau0, h.tau_decay, h.tau_min, L.episode.astype(np.float32)))
    paths = qpos = None
    for name, taus in policies.items():
        greedy = name == "greedy"
        rec = run.env.qpos if greedy and video is not None else None
        out = rollouts(run.trainer, L.params, keys, steps_max, taus, observations=nav and greedy and pictures,
                       record=rec)
        ret, stp, oc = out.returns, out.steps, out.outcomes
        if nav and greedy and pictures:
            paths = [out.observations[s, 0, : int(stp[s, 0]) + 1] for s in range(run.n)]
        if rec is not None:  # the video shows exactly the first evaluated episode of that learner
            qpos = (out.records[video, 0, : int(stp[video, 0]) + 1], float(ret[video, 0]))
        rows = []
        for s in range(run.n):
            row = {"learner": s, "setting": table[s]["setting"], "seed_index": table[s]["seed_index"],
                   "episodes_trained": int(L.episode[s]), **stats(ret[s], stp[s], oc[s], goal)}
            if taus is not None:
                row["tau"] = float(taus[s])
            if out.terms is not None:  # why the return is what it is: each reward term's mean episode sum
                row["reward_terms"] = {k: float(out.terms[k][s].mean()) for k in run.env.reward_terms}
            rows.append(row)
        overall = {"mean_return": float(ret.mean()), "std_of_learner_means": float(ret.mean(1).std())}
        if goal:
            overall["success_rate"] = float((oc == OUTCOME_SUCCESS).mean())
        overall["mean_length"] = float(stp.mean())
        if out.terms is not None:
            overall["reward_terms"] = {k: float(out.terms[k].mean()) for k in run.env.reward_terms}
        # every learner's episodes alike (a greedy policy from a deterministic start): their std is 0 by construction
        same = bool(episodes > 1 and (ret == ret[:, :1]).all() and (stp == stp[:, :1]).all())
        result["policies"][name] = {"per_learner": rows, "overall": overall, "identical_episodes": same}
    suffix = f"-{step}" if named else ""
    if write:
        from ..io.runfiles import atomic_write

        if nav and pictures and paths is not None:
            from ..io import plotting

            ok = int(sum(r.get("success_rate", 0) > 0 for r in result["policies"]["greedy"]["per_learner"]))
            img = run.dir / f"eval-map{suffix}.png"
            plotting.nav_map(img, run.env, run.aset.net, paths,
                             f"greedy paths at checkpoint {step} ({ok}/{run.n} reach the goal)")
            result["map"] = str(img)
        if video is not None:
            from ..io import render

            out = render.render_learner(run, video, *qpos, run.dir / f"video-learner{video}{suffix}.{video_format}",
                                        run.dir / f"frames-learner{video}{suffix}.png", fps=fps)
            result["video"] = out
        path = run.dir / f"evaluation{suffix}.json"
        atomic_write(path, json.dumps(result, indent=1))
        result["json"] = str(path)
    return result


def format_table(result: dict) -> str:
    """The per-learner table of :func:`evaluate`'s result (a success column only for a task with a goal state)."""
    goal = result.get("goal_state", True)
    trained = result["episodes_trained"]
    lines = [f"{result['method']} on {result['task']}, checkpoint step {result['step']} "
             f"({result['checkpoint_reason']}; episodes trained {min(trained)}"
             + (f"-{max(trained)}" if max(trained) != min(trained) else "")
             + f"), {result['eval_episodes']} episodes per learner"]
    for name, pol in result["policies"].items():
        note = ""
        if pol.get("identical_episodes"):
            note = (f" (deterministic: each learner's {result['eval_episodes']} episodes are identical, so std is 0; "
                    "episodes=1 gives the same numbers)")
        lines.append(f"\n{name} policy{note}")
        head = f"{'learner':>7} {'setting':>7} {'seed':>4} {'trained':>7} {'mean ret':>10} {'std':>9} " \
               + (f"{'success':>7} " if goal else "") + f"{'mean len':>9}" + (f" {'tau':>9}" if name == "boltzmann" else "")
        lines.append(head)
        for r in pol["per_learner"]:
            lines.append(f"{r['learner']:>7} {r['setting']:>7} {r['seed_index']:>4} {r['episodes_trained']:>7} "
                         f"{r['mean_return']:>10.4f} {r['std_return']:>9.4f} "
                         + (f"{r['success_rate']:>7.2f} " if goal else "")
                         + f"{r['mean_length']:>9.1f}" + (f" {r['tau']:>9.3g}" if "tau" in r else ""))
        o = pol["overall"]
        lines.append(f"{'all':>7} {'':>7} {'':>4} {'':>7} {o['mean_return']:>10.4f} "
                     f"{o['std_of_learner_means']:>9.4f} " + (f"{o['success_rate']:>7.2f} " if goal else "")
                     + f"{o['mean_length']:>9.1f}")
        if "reward_terms" in o:  # the mean return as the sum of the task's reward terms
            lines.append("mean episode sum of each reward term: "
                         + ", ".join(f"{k} {v:.4f}" for k, v in o["reward_terms"].items()))
    lines.append("\nstd: over a learner's episodes (row 'all': of the learners' means)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from ..io.safety import backend_problem, os_error_line

    argv = sys.argv[1:] if argv is None else argv
    try:
        from ..io.render import check_gl_env

        check_gl_env()  # an invalid $MUJOCO_GL breaks ``import mujoco`` (the humanoid env) otherwise
        args = parse_args(argv)
        problem = backend_problem()
        if problem:
            raise EvaluationError(problem)
        if args.list_checkpoints:
            print(format_checkpoints(args.run, list_checkpoints(args.run)))
            return 0
        result = evaluate(args.run, **{k: getattr(args, k) for k in EvalConfig.keys() if k != "run"})
    except CheckpointError as e:  # EvaluationError, RenderError and checkpoint faults
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        raise  # stdout's reader went away (wfjax.io.safety.quiet_broken_pipe)
    except OSError as e:  # a full disk, a read-only run folder
        print(f"error: {os_error_line(e, 'write')}", file=sys.stderr)
        return 2
    print(format_table(result))
    print(f"\nwritten: {result['json']}" + (f", {result['map']}" if "map" in result else "")
          + (f", {', '.join(result['video'].values())}" if "video" in result else ""))
    return 0
