"""The resolved config (a run folder's ``config.yaml``, its checkpoint hash) of every task × method and a
few overrides, to check that a change to the configs or the schema resolves every run as before:

    git checkout OLD && python -m benchmarks.resolved_configs --out /tmp/old.json
    git checkout NEW && python -m benchmarks.resolved_configs --out /tmp/new.json --compare /tmp/old.json

Besides ``config.yaml`` it records the run-time settings (session, checkpoint, distributed) of each
case. Nothing is trained (the envs and action sets are built).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from wfjax.cli.config import build, choices
from wfjax.cli.train import compose
from wfjax.core.schema import Session, checkpoint_config
from wfjax.io.checkpoint import config_hash

EXTRA = [["task=crawl", "method=dcob", "learner.gamma=0.95", "method.trace_max=.inf"],
         ["sweep.alpha0=[0.3,0.5]", "seeds=3"], ["task=jump", "task.env.friction=2", "physics=mjx"],
         ["loop.sync_actions=false", "checkpoint.keep=null", "cpu_devices=null"], []]


def cases() -> list[list[str]]:
    return [[f"task={t}", f"method={m}"] for t in choices("task") for m in choices("method")] + EXTRA


def resolve(args: list[str]) -> dict:
    cfg = compose(args)
    c = build(cfg)
    return {"config.yaml": c.resolved, "hash": config_hash(c.resolved), "session": Session.from_mapping(cfg).as_dict(),
            "checkpoint": repr(checkpoint_config(cfg.get("checkpoint") or {})),
            "distributed": cfg.get("distributed")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--compare", type=Path, default=None, help="a file of an earlier --out")
    a = ap.parse_args()
    out = {" ".join(args) or "(no overrides)": resolve(args) for args in cases()}
    text = json.dumps(out, indent=1, sort_keys=True, default=str)
    a.out.write_text(text)
    print(f"{len(out)} cases written to {a.out}")
    if a.compare is None:
        return 0
    old = json.loads(a.compare.read_text())
    differ = [k for k in sorted(set(old) | set(out)) if json.dumps(old.get(k), sort_keys=True, default=str)
              != json.dumps(json.loads(text).get(k), sort_keys=True, default=str)]
    print("identical" if not differ else f"differ: {differ}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
