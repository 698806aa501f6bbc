#!/usr/bin/env bash
# Interventions on ordering (issue 48), held out included: ConceptACT as shipped and concept_proj_init=xavier at
# the full budget (12 000 steps), dev seeds 0 then 1, trained by the concept-signal issue's full-budget stage
# (bench_concept_screen.py, Heads beside them as its reference), then intervened on, training then held-out
# configurations. Resumable: finished jobs and finished intervention lines are skipped.
#
#   SNAP=../snap setsid nohup nice -n 10 benchmarks/interventions_ordering.sh > LOG 2>&1 &
#
# Copy docs/concept_signal/full into outputs/full and docs/interventions/*.jsonl into outputs/interventions
# first, so that what is recorded is not run again.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/chain_env.sh"
# It runs beside the screening's two processes: one thread, passive (conceptact/threads.py).
export CONCEPTACT_PROCESSES=${CONCEPTACT_PROCESSES:-2}
for seed in 0 1; do
  "$PY" "$SNAP/benchmarks/bench_concept_screen.py" --dataset outputs/ordering_data --steps 12000 --seeds $seed \
    --workers 1 --out outputs/full --variant "xavier proj: --policy.concept_proj_init=xavier"
  for pair in "ord12k-s$seed=outputs/full/ordering/as_shipped/runs/s$seed" \
    "ord12k-xavier-s$seed=outputs/full/ordering/xavier_proj/runs/s$seed"; do
    for split in train eval; do
      "$PY" "$SNAP/benchmarks/bench_interventions.py" --checkpoint "$pair" --dataset outputs/ordering_data \
        --task ordering --split $split --episodes 20 --out outputs/interventions --control
    done
  done
done
