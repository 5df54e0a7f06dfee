#!/usr/bin/env bash
# Copy the small files of the run folders of results/gym/run.sh into results/gym/<DEST>/ (the
# episode tables and most checkpoints stay out of the repository: curves.csv holds their bins).
#   bash results/gym/collect.sh RUNS DEST [RUN-WITH-CHECKPOINT ...]
set -euo pipefail
RUNS=${1:?RUNS}; DEST=results/gym/${2:?DEST}; shift 2
for src in "$RUNS"/*/; do
  d=$(basename "$src"); [ -f "$src/config.yaml" ] || continue
  mkdir -p "$DEST/$d"
  cp "$src"/{config.yaml,summary.json,evaluation.json,learners.csv,bf.dat,bf.sha256,checkpoint.json} "$DEST/$d/"
  cp "$src"/*.gif "$src"/frames-*.png "$DEST/$d/" 2>/dev/null || true
  grep -v "UserWarning\|warnings.warn" "$RUNS/$d.log" > "$DEST/$d.log"
done
for d in "$@"; do cp -r "$RUNS/$d/checkpoints" "$DEST/$d/"; done
