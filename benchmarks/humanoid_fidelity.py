"""Humanoid fidelity study (issue 13): return distributions of the near-random DCOB policy against
the reference implementation's own agents, one factor at a time.

With τ0 = 5 (the reference jump agent's temperature) the first episodes are near-uniform random
choices among the DCOB actions, so the return distribution measures the environment (robot, PD
gains, contacts, rewards) and the action set (basis functions) rather than learning. The reference
figures (its own DCOB agents; issue 13): jump, first 20 episodes mean −0.65, 30 % positive, best
+1.36; crawl, first 20 episodes mean −38.6, 5.8 % positive episodes over 447, best +42.7.

    python -m benchmarks.humanoid_fidelity --task jump --out results/humanoid_fidelity
    python -m benchmarks.humanoid_fidelity --task crawl --settings ref_gains,ref_gains_ref_bf

Settings are named override lists (SETTINGS); ``--seeds`` × ``--episodes`` episodes each (one batch
of learners, ``physics=auto``). Writes ``<task>.json`` (per setting: the overrides, per-episode
returns, statistics) and ``<task>.md`` (a table), atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REF_BF = Path(__file__).resolve().parents[2] / "shared" / "data" / "humanoid_ngnet300.dat"
REFERENCE = {  # the reference implementation's DCOB agents (issue 13)
    "jump": {"first20_mean": -0.65, "first20_positive": 0.30, "best": 1.36},
    "crawl": {"first20_mean": -38.6, "all_positive": 0.058, "best": 42.7},
}
SETTINGS = {
    "defaults": [],  # reference gains, bubble300, no-slip floor; crawl DCOB: full-state abbreviation
    "defaults_round1": ["task.env.friction=null", "task.env.cone=pyramidal"],  # + crawl: method.abbreviate_distance=joints
    "old_defaults": ["task.env.gains=paper", "bf=wfjax/data/humanoid_em202_full.dat"],  # before 2026-12-15
    "ref_gains_em202": ["task.env.gains=reference", "bf=wfjax/data/humanoid_em202_full.dat"],
    "ref_gains_ref_bf": ["task.env.gains=reference", f"bf={REF_BF}"],
    "paper_gains_ref_bf": ["task.env.gains=paper", f"bf={REF_BF}"],
    "paper_gains_bubble300": ["task.env.gains=paper"],
    "ref_gains_grid300": ["task.env.gains=reference", "bf=wfjax/data/humanoid_grid300.dat"],
    "reference_semantics": ["loop.finish_action=true", "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
    "physics_dt_0.2ms": ["task.env.physics_dt=0.0002"],
    # crawl fidelity (issue 13 item 1): one reference (ODE) fact at a time on top of the defaults
    "elliptic_cone": ["task.env.cone=elliptic"],
    "friction_inf": ["task.env.cone=elliptic", "task.env.friction=100"],  # ODE mu = inf (pyramidal sinks)
    "noslip": ["task.env.noslip_iterations=10"],
    "collide_all": ["task.env.collide_all=true"],
    "stiff_contact": ["task.env.physics_dt=0.0002", "task.env.contact_timeconst=0.0005", "task.env.contact_dampratio=0.7"],
    "armature_0": ["task.env.armature=0"],
    "ode_all": ["task.env.physics_dt=0.0002", "task.env.armature=0", "task.env.cone=elliptic", "task.env.friction=100",
                "task.env.noslip_iterations=10", "task.env.collide_all=true", "task.env.contact_timeconst=0.0005",
                "task.env.contact_dampratio=0.7"],
    "hold_first": ["method.hold_first=true"],
    "state_abbrev": ["method.abbreviate_distance=state"],
    "state_abbrev_ref_bf": ["method.abbreviate_distance=state", f"bf={REF_BF}"],
    "ref_agent": ["method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}", "loop.finish_action=true",
                  "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
    "ref_agent_no_semantics": ["method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}"],
    # the ablation of ode_all_ref_agent (results/humanoid_fidelity/README.md)
    "noslip_friction_ref_agent": ["task.env.cone=elliptic", "task.env.friction=100", "task.env.noslip_iterations=10",
                                  "method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}",
                                  "loop.finish_action=true", "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
    "friction_ref_agent": ["task.env.cone=elliptic", "task.env.friction=100",
                           "method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}",
                           "loop.finish_action=true", "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
    "ode_friction_ref_agent": ["task.env.physics_dt=0.0002", "task.env.armature=0", "task.env.cone=elliptic",
                               "task.env.friction=100", "task.env.noslip_iterations=10",
                               "method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}",
                               "loop.finish_action=true", "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
    "friction_state_abbrev": ["task.env.cone=elliptic", "task.env.friction=100", "method.abbreviate_distance=state"],
    "friction_state_abbrev_ref_bf": ["task.env.cone=elliptic", "task.env.friction=100", "method.abbreviate_distance=state",
                                     f"bf={REF_BF}"],
    "ode_all_ref_agent": ["task.env.physics_dt=0.0002", "task.env.armature=0", "task.env.cone=elliptic",
                          "task.env.friction=100", "task.env.noslip_iterations=10", "task.env.collide_all=true",
                          "task.env.contact_timeconst=0.0005", "task.env.contact_dampratio=0.7",
                          "method.abbreviate_distance=state", "method.hold_first=true", f"bf={REF_BF}",
                          "loop.finish_action=true", "loop.bootstrap_terminal=true", "loop.select_before_update=true"],
}


def stats(returns: np.ndarray) -> dict:
    """returns (seeds, episodes): first-20 and all-episode statistics, pooled over seeds."""
    first = returns[:, :20]
    return {"episodes": int(returns.size), "first20_mean": round(float(first.mean()), 3),
            "first20_positive": round(float((first > 0).mean()), 3), "all_mean": round(float(returns.mean()), 3),
            "all_positive": round(float((returns > 0).mean()), 3), "best": round(float(returns.max()), 3),
            "median": round(float(np.median(returns)), 3)}


def run_setting(task: str, overrides: list[str], seeds: int, episodes: int) -> tuple[np.ndarray, np.ndarray, float]:
    from wfjax.cli.train import compose
    from wfjax.cli.run import Run

    cfg = compose([f"task={task}", "method=dcob", f"seeds={seeds}", f"episodes={episodes}", "learner.tau0=5.0",
                   "progress=false", *overrides])
    run = Run(cfg, None)  # no run folder
    t0 = time.perf_counter()
    run.train(progress=False)
    _, rec = run.carry
    return np.asarray(rec.returns)[:seeds], np.asarray(rec.lengths)[:seeds], time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=["jump", "crawl"], required=True)
    p.add_argument("--settings", default=",".join(SETTINGS), help="comma list of " + ",".join(SETTINGS))
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--out", type=Path, default=Path("results/humanoid_fidelity"))
    a = p.parse_args(argv)
    names = [n for n in a.settings.split(",") if n]  # --settings "": only redraw the table
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        sys.exit(f"error: unknown settings {unknown}; choose from {', '.join(SETTINGS)}")
    from wfjax.train.batch import machine
    from wfjax.io.runfiles import atomic_write

    path = a.out / f"{a.task}.json"
    result = json.loads(path.read_text()) if path.exists() else {"settings": {}}
    result.update(command="python " + " ".join(sys.argv), machine=machine(), reference=REFERENCE[a.task],
                  task=a.task, seeds=a.seeds, episodes=a.episodes)
    for name in names:
        ov = SETTINGS[name]
        if any(str(REF_BF) in o for o in ov) and not REF_BF.exists():
            print(f"{name}: skipped ({REF_BF} not found)")
            continue
        returns, lengths, wall = run_setting(a.task, ov, a.seeds, a.episodes)
        row = {"overrides": ov, "command": "python " + " ".join(sys.argv), **stats(returns), "mean_length_steps": round(float(lengths.mean()), 1),
               "wall_s": round(wall, 1), "returns": returns.round(4).tolist()}
        result["settings"][name] = row
        print(name, json.dumps({k: v for k, v in row.items() if k != "returns"}), flush=True)
        a.out.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json.dumps(result, indent=1))
    ref = REFERENCE[a.task]
    lines = [f"# {a.task}: near-random DCOB (τ0 = 5), {a.seeds} seeds × {a.episodes} episodes per setting", "",
             f"Reference DCOB agent: {json.dumps(ref)}", "",
             "| setting | overrides | first 20: mean / positive | all: mean / positive / best | mean length [steps] |",
             "|---|---|---|---|---|"]
    for name, r in result["settings"].items():
        ov = " ".join(o.replace(str(REF_BF), "<shared>/humanoid_ngnet300.dat") for o in r["overrides"]) or "(defaults)"
        lines.append(f"| {name} | `{ov}` | {r['first20_mean']} / {r['first20_positive']:.0%} | "
                     f"{r['all_mean']} / {r['all_positive']:.1%} / {r['best']} | {r['mean_length_steps']} |")
    atomic_write(a.out / f"{a.task}.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
