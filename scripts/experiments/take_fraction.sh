#!/usr/bin/env bash
# What motion data is worth (issue 34, docs/results.md "What motion data is worth"): the lifter
# of config/train/heldout/lifter.yaml trained on the motion samples of a quarter, a half and all
# of the held-out benchmark's training takes (motion.train_take_fraction; the dropped takes are
# chosen by a stable hash), on one stage 1, and scored on test and unseen. Its real keypoints are
# off (train.lifter.real_fraction 0) in every run, since they come from frames of every training
# take; the error model still copies stage 1's errors on all of them (errors, not motion).
#   STAGE1=runs/heldout/stage1/stage1.ckpt scripts/experiments/take_fraction.sh
# SCORE=keypoints scores each lifter on stage 1's cached keypoints of test and unseen
# ($KEYPOINTS/test.kpt, unseen.kpt: `keypoints --from`, the lift without its mirror averaging,
# about 2 mm above a full eval) instead of a full `eval`; PARALLEL=1 trains the fractions at once.
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
bench=${DATA:-/work/datasets/heldout-27k}
runs=${RUNS:-$repo/runs/take-fraction}
stage1=${STAGE1:-$repo/runs/heldout/stage1/stage1.ckpt}
keypoints=${KEYPOINTS:-$repo/runs/heldout/keypoints-scratch}  # that stage 1's, cached by the first run
fractions=${FRACTIONS:-0.25 0.5 1}
score=${SCORE:-eval}
mkdir -p "$runs" "$keypoints"
train() {
  local f=$1 out=$runs/f$1
  if [ ! -f "$out/model.ckpt" ]; then
    "$bin" train --config "$repo/config/train/heldout/lifter.yaml" --data "$bench" --out "$out" \
      --init "$stage1" --set data.keypoints_dir="$keypoints" --set motion.train_take_fraction="$f" \
      --set train.lifter.real_fraction=0 > "$runs/lifter-f$f.log" 2>&1
  fi
}
if [ "${PARALLEL:-0}" = 1 ]; then
  for f in $fractions; do train "$f" & done
  wait
fi
for f in $fractions; do
  train "$f"
  out=$runs/f$f
  takes=$(grep -o 'motion samples from [0-9]* training takes' "$runs/lifter-f$f.log" | grep -o '[0-9]*' | head -1)
  if [ "$score" = keypoints ]; then
    for split in test unseen; do
      "$bin" keypoints --model "$out/model.ckpt" --from "$keypoints/$split.kpt" --threads 1 \
        > "$runs/keypoints-f$f-$split.log" 2>&1
      echo "fraction $f ($takes takes), $split: $(grep 'lifter MPJPE' "$runs/keypoints-f$f-$split.log")"
    done
  else
    "$bin" eval --model "$out/model.ckpt" --data "$bench" --split test,unseen \
      --json "$runs/f$f.json" > "$runs/eval-f$f.log" 2>&1
    echo "fraction $f ($takes takes): $(tail -n 3 "$runs/eval-f$f.log" | tr '\n' ' ')"
  fi
done
