#!/usr/bin/env python
"""Generate the humanoid basis-function sets (paper §VI-A) into wfjax/data/ with a JSON record of
the command, seed and statistics next to each file.

    python scripts/make_basis.py em --units 202 --seed 0 --dims full   # EM on random DCOB-style motions
    python scripts/make_basis.py em --units 202 --seed 0          # the same on the joint angles only
    python scripts/make_basis.py grid --units 300                  # deterministic space-filling set
"""
import argparse
import sys

from wfjax.basis_cli import main

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kind", choices=["em", "grid", "bubble"])
    ap.add_argument("--units", type=int, default=202)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--task", default="crawl", choices=["crawl", "jump"], help="env used to collect states (em)")
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--steps", type=int, default=4000, help="control steps per robot (em)")
    ap.add_argument("--iters", type=int, default=100, help="EM iterations")
    ap.add_argument("--dims", default="joints", choices=["joints", "pose", "full"],
                    help="state dimensions the EM units cover: the 5 joint angles, + torso height and "
                         "orientation, or the full 21-D state (see benchmarks/bf_dimension_study.py)")
    ap.add_argument("--out", default=None, help="output .dat (default wfjax/data/humanoid_<kind><units>[_<dims>].dat)")
    sys.exit(main(ap.parse_args(), sys.argv))
