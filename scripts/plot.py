#!/usr/bin/env python
"""Overlay learning curves of run folders (Fig. 3 / Fig. 5 style).

    python scripts/plot.py --out results/nav/fig3.png --title "navigation" \
        runs/nav-dcob:DCOB runs/nav-wfdcob:WF-DCOB runs/nav-wf10:WF-10
"""
import argparse
import sys

from wfjax.reporting import overlay_runs

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="RUN_DIR[:LABEL] (label defaults to the method name)")
    ap.add_argument("--out", required=True, help="output PNG")
    ap.add_argument("--title", default="")
    ap.add_argument("--zoom-from", type=float, default=0.5, help="fraction of the run where the zoom starts; <0: no zoom")
    ap.add_argument("--linear-x", action="store_true", help="linear episode axis (default: log)")
    ap.add_argument("--ci", action="store_true", help="95%% confidence band of the mean over learners")
    ap.add_argument("--smooth", type=int, default=1, help="average each learner's returns over N episodes first")
    a = ap.parse_args()
    try:
        overlay_runs(a.runs, a.out, a.title, None if a.zoom_from < 0 else a.zoom_from, not a.linear_x,
                     ci=a.ci, smooth=a.smooth)
    except (OSError, ValueError) as e:  # missing runs, unwritable --out
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
