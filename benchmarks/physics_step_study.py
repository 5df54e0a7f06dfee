"""Physics-step study of the humanoid01 model (issue 3, item 3).

For each candidate MuJoCo step h, run two scripted 2-s motions with the command held over each 5 ms
control step — a crawling-like motion (fall forward, then rhythmic arm/leg strokes) and a jump
(crouch, then extend) — and compare the joint and torso trajectories (sampled every control step)
with a much smaller reference step. The study uses C MuJoCo (float64) on the same model and options
as the env (``wfjax.envs.humanoid_model.load_mj_model``); MJX reproduces C MuJoCo (tested in
``tests/test_humanoid_env.py``), and C MuJoCo's ``implicitfast`` already ignores clamped actuators,
like the env's MJX step.

    python -m benchmarks.physics_step_study --out results/humanoid_physics_step
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from wfjax.envs import humanoid_model as hm

CONTROL_DT = hm.CONTROL_DT


def crawl_script(t: float) -> np.ndarray:
    """Crawling-like command (rad): lean forward on the arms, then 1.5 Hz strokes."""
    w = 2 * math.pi * 1.5
    if t < 0.4:
        return np.array([1.6, 0.3, 0.9, -1.2, 0.3])
    s, c = math.sin(w * t), math.cos(w * t)
    return np.array([1.4 + 0.8 * s, 0.4 + 0.4 * c, 0.8 + 0.5 * c, -1.2 + 0.6 * s, 0.3 + 0.4 * s])


def jump_script(t: float) -> np.ndarray:
    """Jump command: crouch for 0.6 s, then extend everything at once and swing the arms up."""
    if t < 0.6:
        return np.array([-0.5, 0.0, 1.0, -2.0, 1.0])
    return np.array([2.5, 0.0, -0.2, 0.0, -0.3])


def rollout(m: mujoco.MjModel, script, duration: float):
    """Roll out ``script`` for ``duration`` s; returns (joints (T,5), torso (T,7), finite, wall s)."""
    d = mujoco.MjData(m)
    a = hm.coupling_matrix().astype(np.float64)
    n_sub = int(round(CONTROL_DT / m.opt.timestep))
    left = [m.jnt_qposadr[m.joint(f"J{j}").id] for j in hm.LEFT_JOINTS]
    joints, torso = [], []
    t0 = time.perf_counter()
    finite = True
    for k in range(int(round(duration / CONTROL_DT))):
        d.ctrl[:] = a @ script(k * CONTROL_DT)
        for _ in range(n_sub):
            mujoco.mj_step(m, d)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            finite = False
            break
        joints.append(d.qpos[left].copy())
        torso.append(d.qpos[:7].copy())
    wall = time.perf_counter() - t0
    return np.array(joints), np.array(torso), finite, wall


def compare(ref, run):
    jr, tr, _, _ = ref
    j, t, finite, _ = run
    if not finite or len(j) != len(jr):
        return {"finite": False}
    dj = np.abs(j - jr)
    dp = np.linalg.norm(t[:, :3] - tr[:, :3], axis=1)
    return {
        "finite": True,
        "joint_max_err_rad": float(dj.max()),
        "joint_rms_err_rad": float(np.sqrt((dj**2).mean())),
        "torso_pos_max_err_m": float(dp.max()),
        "torso_pos_rms_err_m": float(np.sqrt((dp**2).mean())),
        "torso_quat_max_err": float(np.abs(t[:, 3:] - tr[:, 3:]).max()),
        "final_torso_xyz": [float(v) for v in t[-1, :3]],
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dts", default="0.00025,0.0005,0.001,0.00125,0.0025,0.005")
    p.add_argument("--ref-dt", type=float, default=0.0001)
    p.add_argument("--duration", type=float, default=2.0)
    p.add_argument("--gains", default="paper,reference")
    p.add_argument("--tol-joint-rms", type=float, default=0.05, help="rad, RMS over the 2 s and 5 joints")
    p.add_argument("--tol-torso-rms", type=float, default=0.01, help="m, RMS torso position error")
    p.add_argument("--armature", type=float, default=1e-4, help="hinge armature [kg m^2]")
    p.add_argument("--out", default="results/humanoid_physics_step")
    args = p.parse_args(argv)
    dts = [float(x) for x in args.dts.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scripts = {"crawl": crawl_script, "jump": jump_script}
    res = {
        "command": "python " + " ".join([sys.argv[0]] + (argv if argv is not None else sys.argv[1:])),
        "machine": platform.platform(),
        "mujoco": mujoco.__version__,
        "ref_dt": args.ref_dt,
        "armature": args.armature,
        "duration_s": args.duration,
        "tolerance": {"joint_rms_rad": args.tol_joint_rms, "torso_pos_rms_m": args.tol_torso_rms},
        "runs": [],
    }
    for gains in args.gains.split(","):
        refs = {}
        for name, sc in scripts.items():
            m = hm.load_mj_model(hm.PhysicsConfig(physics_dt=args.ref_dt, gains=gains, armature=args.armature))
            refs[name] = rollout(m, sc, args.duration)
            print(f"[{gains}] ref {name}: final torso {refs[name][1][-1, :3]}", flush=True)
            if args.armature > 0:  # how much the armature itself changes the behaviour (at ref_dt)
                m0 = hm.load_mj_model(hm.PhysicsConfig(physics_dt=args.ref_dt, gains=gains, armature=0.0))
                c = compare(rollout(m0, sc, args.duration), refs[name])
                res.setdefault("armature_effect_at_ref_dt", []).append({"gains": gains, "motion": name, **c})
        for dt in dts:
            m = hm.load_mj_model(hm.PhysicsConfig(physics_dt=dt, gains=gains, armature=args.armature))
            row = {"gains": gains, "dt": dt}
            for name, sc in scripts.items():
                run = rollout(m, sc, args.duration)
                c = compare(refs[name], run)
                c["c_mujoco_steps_per_s"] = (args.duration / dt) / run[3]
                row[name] = c
            ok = all(
                row[n].get("finite")
                and row[n]["joint_rms_err_rad"] <= args.tol_joint_rms
                and row[n]["torso_pos_rms_err_m"] <= args.tol_torso_rms
                for n in scripts
            )
            row["within_tolerance"] = bool(ok)
            res["runs"].append(row)
            print(json.dumps(row), flush=True)
    paper_ok = [r["dt"] for r in res["runs"] if r["gains"] == "paper" and r["within_tolerance"]]
    res["largest_dt_within_tolerance"] = {
        g: max([r["dt"] for r in res["runs"] if r["gains"] == g and r["within_tolerance"]], default=None)
        for g in args.gains.split(",")
    }
    (out / "study.json").write_text(json.dumps(res, indent=1))
    lines = [
        "# humanoid01 physics-step study",
        "",
        f"Command: `{res['command']}` (C MuJoCo {res['mujoco']}, float64; same model/options as the env).",
        f"Reference step {args.ref_dt*1e3:g} ms; scripted crawl-like and jump motions over {args.duration:g} s,",
        "command held per 5 ms control step; errors sampled every control step against the reference.",
        f"Tolerance: joint RMS ≤ {args.tol_joint_rms} rad and torso-position RMS ≤ {args.tol_torso_rms} m, both motions.",
        "",
        "| gains | dt [ms] | crawl joint rms / max [rad] | crawl torso rms / max [mm] | jump joint rms / max [rad] | jump torso rms / max [mm] | ok |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["runs"]:
        cells = []
        for n in scripts:
            c = r[n]
            if not c.get("finite"):
                cells += ["unstable", "unstable"]
            else:
                cells += [
                    f"{c['joint_rms_err_rad']:.3f} / {c['joint_max_err_rad']:.3f}",
                    f"{1e3*c['torso_pos_rms_err_m']:.1f} / {1e3*c['torso_pos_max_err_m']:.1f}",
                ]
        lines.append(f"| {r['gains']} | {r['dt']*1e3:g} | " + " | ".join(cells) + f" | {'yes' if r['within_tolerance'] else 'no'} |")
    for e in res.get("armature_effect_at_ref_dt", []):
        lines.append(
            f"Armature {args.armature:g} vs none at the reference step ({e['gains']}, {e['motion']}): joint RMS "
            f"{e['joint_rms_err_rad']:.3f} rad, torso RMS {1e3*e['torso_pos_rms_err_m']:.1f} mm."
        )
    lines += ["", f"Largest step within tolerance: {res['largest_dt_within_tolerance']} (paper gains: {max(paper_ok, default=None)})."]
    (out / "study.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
