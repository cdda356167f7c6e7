#!/bin/bash
# Round-robin results runner: every stage resumes from its JSONL, so re-running continues where it stopped.
cd "$(dirname "$0")/../.."
B=".venv/bin/drnav bench --workers 1 --no-progress --seed 0"
R=bench/results/runs
M="fbe esc doubly-right doubly-right-mv oracle-perception"
SPLITS="uncommon appearance appearance-distract spatial spatial-distract hidden hidden-distract"
stage() { echo "== $(date -u +%H:%M:%S) $*"; "$@" 2>&1 | tail -1; }
for m in $M; do stage $B --suite robothor --method $m --episodes 20 --out $R/robothor/$m; done
for s in $SPLITS; do for m in $M; do stage $B --suite pasture:$s --method $m --episodes 8 --out $R/pasture-$s/$m; done; done
for p in weak-validator strong-validator perfect; do stage $B --suite robothor --method doubly-right --perception-profile $p --episodes 20 --out $R/sweep-$p/doubly-right; done
for p in weak-validator strong-validator perfect; do stage $B --suite robothor --method esc --perception-profile $p --episodes 20 --out $R/sweep-$p/esc; done
for m in fbe esc doubly-right; do stage $B --suite robothor --method $m --world-priors shuffled --episodes 20 --out $R/shuffled/$m; done
for n in 40 60 80 100 150 200; do
  for m in $M; do stage $B --suite robothor --method $m --episodes $n --out $R/robothor/$m; done
  for s in $SPLITS; do for m in $M; do stage $B --suite pasture:$s --method $m --episodes $((n/2)) --out $R/pasture-$s/$m; done; done
done
echo "== $(date -u +%H:%M:%S) all done"
