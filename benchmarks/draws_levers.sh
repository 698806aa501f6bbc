#!/usr/bin/env bash
# Every draw (issue 47): the baseline, then each lever alone in the protocol's order, with its stopping rule
# (docs/learning.md, "Every draw"). Resumable: recorded draws are skipped, a stopped lever stays stopped, and a
# lever with no draw left to run collects no data.
#
#   benchmarks/draws_levers.sh [OUT]          # OUT defaults to outputs/draws
#
# Long runs go from a snapshot of the tree, so that editing the checkout cannot reach a running worker:
#   git worktree add --detach ../snap HEAD && SNAP=../snap setsid nice -n 10 benchmarks/draws_levers.sh > LOG 2>&1 &
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/chain_env.sh"
OUT=${1:-outputs/draws}
DRAWS=("$PY" "$SNAP/benchmarks/bench_draws.py" --seeds 0 1 2 3 4 --out "$OUT")

data() {  # the demo's data (seed 0, three episodes per training configuration) at a demonstrator noise
  local dir=outputs/demo_data
  if [ -n "${1:-}" ]; then dir=outputs/demo_noise$1; fi
  if [ ! -f "$dir/meta/info.json" ]; then
    "$PY" -m conceptact.cli.main collect --task sorting --split train --episodes-per-config 3 --seed 0 \
      --out "$dir" ${1:+--noise "$1"} >&2
  fi
  echo "$dir"
}

lever() {  # LABEL NOISE ARGS...: a lever's draws under the stopping rule, its data collected only if a draw is left
  local label=$1 noise=$2 seed method; shift 2
  [ -f "$OUT/$label/stopped.json" ] && return 0
  for seed in 0 1 2 3 4; do
    for method in act conceptact; do
      if [ ! -f "$OUT/$label/s${seed}_$method.json" ]; then
        "${DRAWS[@]}" --stop-rule --dataset "$(data "$noise")" --label "$label" "$@"
        return 0
      fi
    done
  done
}

"${DRAWS[@]}" --dataset "$(data)" --label cpu
lever noise1 1
# L3 before L2 and L1 2°: the missed draws do not localise the object (docs/learning.md, the order's amendment)
lever shift4 "" --policy.image_shift=4
# L5 (amended after L1 1°): the missed draws reach from the joint state; hide it on half the samples
lever statedrop0.5 "" --policy.state_dropout=0.5
lever shift8 "" --policy.image_shift=8
lever ema0.999 "" --train.ema_decay=0.999
lever noise2 2
# L4 within the demo's 30 minutes: 1.18× and 1.15× the training (docs/learning.md, the protocol's amendment)
lever steps5900 "" --steps 5900
lever batch9 "" --train.batch_size=9
# No single lever on target: every lever beating L0, each at its better setting, together (bench_draws.py --combine)
# Read from the records by the checkout's own code (the snapshot may predate --combine); a failure stops the chain
# here rather than skipping the combination.
combo=$(PYTHONPATH=src "$PY" benchmarks/bench_draws.py --out "$OUT" --combine cpu \
  noise1 shift4 statedrop0.5 shift8 ema0.999 noise2 steps5900 batch9)
if [ -n "$combo" ]; then
  mapfile -t COMBO <<< "$combo"
  "${DRAWS[@]}" --stop-rule "${COMBO[@]}" --label combined
fi
# L6 (amended after L1 2°'s last draw, before any L4 or combined result): the two levers that each held one method
# on every draw but one, together (docs/learning.md, the protocol's L6)
lever noise2-shift4 2 --policy.image_shift=4
