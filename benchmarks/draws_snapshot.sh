#!/usr/bin/env bash
# The code every recorded draw of issue 47 trained with, rebuilt as a worktree from committed objects alone, so a
# fresh machine (whose outputs/ and worktrees are gone) goes on with the same numerics:
#
#   benchmarks/draws_snapshot.sh [DIR]        # DIR defaults to ../snap3; then SNAP=DIR benchmarks/draws_levers.sh
#
# 57d10e0's tree (state dropout, the reach logging, bench_draws --combine) with the concept layer's arithmetic
# from before fe557c4, which reordered it (the same formula, other rounding) after the draws had begun. Checked:
# 60 and 510 training steps at batch 9 write the same weights here as at 23a3c0a, the commit the first
# draws ran, for ACT and for ConceptACT (docs/learning.md, "Every draw"; an AMD EPYC with AVX-512).
set -euo pipefail
DIR=${1:-../snap3}
if [ -e "$DIR" ]; then
  echo "$DIR exists: remove it (git worktree remove $DIR) or name another directory" >&2
  exit 1
fi
git worktree add --detach "$DIR" 57d10e0
git -C "$DIR" checkout fe557c4^ -- src/conceptact/policies/conceptact/modeling_conceptact.py
echo "snapshot ready: SNAP=$DIR benchmarks/draws_levers.sh"
