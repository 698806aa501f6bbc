#!/usr/bin/env bash
# Concept-signal screening (issue 49): the protocol's variants (docs/learning.md, "Concept signal"), both tasks,
# dev seeds 0, 1, 2, seed by seed so that every variant has its first seed before any has its third; within a
# seed the ordering jobs first, then the sorting ones, two side by side (one core each), under the protocol's
# stopping rule (bench_concept_screen.py --stop). Resumable: finished jobs are skipped, an interrupted one resumes.
#
#   benchmarks/concept_screen.sh [OUT]                                # OUT defaults to outputs/screen
#   benchmarks/concept_screen.sh --full OUT "NAME: --policy.FIELD=VALUE ..." ...
#
# --full runs the protocol's second stage: the chosen variants (with the two references) at each task's demo
# budget (bench_concept_screen.py --steps full: sorting 5900, ordering 12 000 steps), the same seeds.
#
# Long runs go from a snapshot of the tree, so that editing the checkout cannot reach a running worker:
#   git worktree add --detach ../snap HEAD && SNAP=../snap setsid nice -n 10 benchmarks/concept_screen.sh > LOG 2>&1 &
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/chain_env.sh"
FULL=0
if [ "${1:-}" = --full ]; then
  FULL=1; shift
  if [ $# -lt 2 ]; then
    echo 'usage: concept_screen.sh --full OUT "NAME: --policy.FIELD=VALUE ..." ... (the chosen variants)' >&2
    exit 2
  fi
fi
OUT=${1:-outputs/screen}
[ $# -gt 0 ] && shift
mkdir -p "$OUT"
# The two task processes start together, so neither sees the other keep a core busy (conceptact/threads.py):
# say so, or each spins two OpenMP threads on both cores (100 % system time,
# steps about 20x slower: 100 steps in 15 minutes, 2026-12-25).
export CONCEPTACT_PROCESSES=${CONCEPTACT_PROCESSES:-2}

NLL="--policy.concept_loss=nll"
NORMAL="--policy.concept_embedding_init=normal"
COMMON=(
  --variant "nll: $NLL"
  --variant "E ~ N(0,1): $NORMAL"
  --variant "nll + E ~ N(0,1): $NLL $NORMAL"
  --variant "nll + E ~ N(0,1) + xavier proj: $NLL $NORMAL --policy.concept_proj_init=xavier"
  --variant "nll + E ~ N(0,1) + residual proj: $NLL $NORMAL --policy.concept_proj_init=residual"  # amended 2026-12-25
  --variant "query positions: --policy.concept_query_position=true"
  --variant "pool scene: --policy.concept_pool=scene"
  --variant "beside: --policy.concept_arrangement=beside"
)
ORDERING_ONLY=(--variant "pool first: --policy.concept_pool=first")
if [ $FULL = 1 ]; then
  CHOSEN=(--steps full)
  for v in "$@"; do CHOSEN+=(--variant "$v"); done
  SORTING=("${CHOSEN[@]}") ORDERING=("${CHOSEN[@]}")
else
  SORTING=("${COMMON[@]}") ORDERING=("${COMMON[@]}" "${ORDERING_ONLY[@]}")
fi

data() {  # TASK EPISODES_PER_CONFIG: the task's demo data (seed 0), collected once
  local dir=outputs/$1_data
  [ "$1" = sorting ] && dir=outputs/demo_data  # the every-draw runs' name for the demo's sorting data
  if [ ! -f "$dir/meta/info.json" ]; then
    "$PY" -m conceptact.cli.main collect --task "$1" --split train --episodes-per-config "$2" --seed 0 --out "$dir" >&2
  fi
  echo "$dir"
}

screen() {  # DATA VARIANT-ARGS...: the jobs of DATA's task, seed by seed, one at a time
  local dataset=$1 seed; shift
  for seed in 0 1 2; do
    "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --dataset "$dataset" --seeds "$seed" --workers 1 --out "$OUT" "$@"
  done
}

sorting_data=$(data sorting 3)
ordering_data=$(data ordering 2)
if [ $FULL = 1 ]; then  # one process per task
  screen "$sorting_data" "${SORTING[@]}" > "$OUT.sorting.log" 2>&1 &
  sorting=$!
  screen "$ordering_data" "${ORDERING[@]}" > "$OUT.ordering.log" 2>&1 &
  ordering=$!
  wait $sorting; wait $ordering
  "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --table "$OUT"
else  # the ordering jobs decide the stopping rule: they go first
  for seed in 0 1 2; do
    "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --dataset "$ordering_data" --seeds "$seed" --workers 2 --stop \
      --out "$OUT" "${ORDERING[@]}" >> "$OUT.ordering.log" 2>&1
    "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --dataset "$sorting_data" --seeds "$seed" --workers 2 --stop \
      --out "$OUT" "${SORTING[@]}" >> "$OUT.sorting.log" 2>&1
  done
  "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --table "$OUT" --stop
fi
