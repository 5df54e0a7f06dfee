#!/usr/bin/env bash
# Plain wire-fitting with raw (un-normalised) wire controls, for the comparison in results/README.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
common="out=results/nav progress=false checkpoint.enabled=false method=wf method.normalized=false cpu_devices=2 overwrite=true"
for w in 10 20 40; do python scripts/train.py method.wires=$w name=wf${w}_raw $common; done
python -m wfjax.io.reporting results/nav wf10_raw:WF-10-raw wf20_raw:WF-20-raw wf40_raw:WF-40-raw > results/nav/table_raw_wf.md
