#!/usr/bin/env bash
# What gravity and the wearer's height are worth to the lifter (issue 35, docs/results.md "Knowing
# down"): the lifter of config/train/heldout/lifter.yaml on one stage 1, trained camera only
# (as it ships), with gravity (model.lifter.gravity_input) and with gravity and height
# (height_input), and with both read in an upright frame (gravity_frame), each with the inputs
# dropped at random in training (train.lifter.gravity_dropout, height_dropout), and each scored on stage 1's keypoints of the held-out
# benchmark's test and unseen splits told nothing, gravity, and gravity and height
# (`keypoints --from ... --context`; down tilted 2° RMS, height ±40 mm).
#   STAGE1=runs/heldout/stage1/stage1.ckpt scripts/experiments/gravity_ablation.sh
# CAMERA_ONLY: an existing camera-only lifter of the same recipe on that stage 1 (skips training
# one). Lifters take ~8 min each on 2 cores, the test and unseen keypoints ~6 min once.
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
bench=${DATA:-/work/datasets/heldout-27k}
runs=${RUNS:-$repo/runs/gravity-ablation}
stage1=${STAGE1:-$repo/runs/heldout/stage1/stage1.ckpt}
keypoints=${KEYPOINTS:-$repo/runs/heldout/keypoints-scratch}  # that stage 1's, shared with its other lifters
mkdir -p "$runs" "$keypoints"

for split in test unseen; do
  if [ ! -f "$keypoints/$split.kpt" ]; then
    "$bin" keypoints --model "$stage1" --mirror-average --data "$bench" --split "$split" \
      --out "$keypoints/$split.kpt" > "$runs/keypoints-$split.log" 2>&1
  fi
done

declare -A inputs=([camera]="" [gravity]="--set model.lifter.gravity_input=true"
  [gravity-height]="--set model.lifter.gravity_input=true --set model.lifter.height_input=true"
  [gravity-frame-height]="--set model.lifter.gravity_input=true --set model.lifter.height_input=true --set model.lifter.gravity_frame=true")
for variant in camera gravity gravity-height gravity-frame-height; do
  model=$runs/$variant/model.ckpt
  if [ "$variant" = camera ] && [ -n "${CAMERA_ONLY:-}" ]; then model=$CAMERA_ONLY; fi
  if [ ! -f "$model" ]; then
    # shellcheck disable=SC2086 # the --set pairs split on purpose
    "$bin" train --config "$repo/config/train/heldout/lifter.yaml" --data "$bench" \
      --out "$runs/$variant" --init "$stage1" --set data.keypoints_dir="$keypoints" \
      ${inputs[$variant]} > "$runs/lifter-$variant.log" 2>&1
  fi
  for split in test unseen; do
    for context in none gravity gravity,height; do
      log=$runs/eval-$variant-$split-${context/,/-}.log
      "$bin" keypoints --from "$keypoints/$split.kpt" --model "$model" --context "$context" \
        > "$log" 2>&1
      echo "$variant lifter, $split, told $context: $(grep -o 'lifter MPJPE.*' "$log")"
    done
  done
done
