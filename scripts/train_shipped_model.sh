#!/usr/bin/env bash
# Reproduces the shipped model (docs/model-card.md, "training"): the 2026-12-17 model's stage 1
# is continued on a never-repeating stream of rendered frames, then the geometric lifter is
# trained on top of it, and the result is scored on validation and test.
#   scripts/train_shipped_model.sh               (about 1 h 20 min of both cores, ~5 GB of renders)
#   DATASETS=/big/disk RUNS=runs/shipped scripts/train_shipped_model.sh
# Steps (each skipped when its output exists, so a run that stopped picks up where it was):
# 1. the fixed benchmark (config/synth/benchmark.yaml, seed 2027), for validation, the lifter's
#    real keypoints and the scores;
# 2. stage 1 from the 2026-12-17 model's stage-1 weights (INIT, below) with
#    config/train/stage1-stream.yaml, 6,400 steps on frames rendered as it trains (the
#    benchmark's config and seed, sequences beyond the rendered ones);
# 3. the temporal lifter (config/train/lifter.yaml: windows of 9 consecutive frames, simulated
#    keypoints with pose augmentation and stage 1's keypoints of every training frame, chosen on
#    stage 1's mirror-averaged keypoints of the validation split: docs/model.md "Temporal
#    lifting", "Mirror averaging") on the new stage 1; 4. eval on validation and test.
# The starting weights are the 2026-12-17 model's (stage 1 of the benchmark's `full` run of
# 2026-12-12), taken from git history (commit 759336b), or INIT=FILE.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
datasets=${DATASETS:-/work/datasets}
runs=${RUNS:-$repo/runs/shipped}
init=${INIT:-}
bench=$datasets/bench-27k
mkdir -p "$runs"
if [ -z "$init" ]; then
  init=$runs/ego3dpose-lite-2026-12-17.ckpt
  if [ ! -f "$init" ]; then
    git -C "$repo" show 759336b:models/ego3dpose-lite.ckpt > "$init.tmp" && mv "$init.tmp" "$init"
  fi
fi

if [ ! -f "$bench/test.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark.yaml" --out "$bench" --frames 27000 --seed 2027
fi

stage1=$runs/stage1-stream/stage1.ckpt
if [ ! -f "$stage1" ]; then
  "$bin" train --config "$repo/config/train/stage1-stream.yaml" --data "$bench" \
    --out "$runs/stage1-stream" --set train.init_checkpoint="$init" \
    > "$runs/stage1-stream.log" 2>&1
fi

if [ ! -f "$runs/lifter/model.ckpt" ]; then
  mkdir -p "$runs/keypoints"
  "$bin" keypoints --model "$stage1" --data "$bench" --split validation --threads 2 \
    --mirror-average --out "$runs/keypoints/validation.kpt" > "$runs/keypoints-validation.log" 2>&1
  "$bin" train --config "$repo/config/train/lifter.yaml" --data "$bench" --out "$runs/lifter" \
    --set train.init_checkpoint="$stage1" --set data.keypoints_dir="$runs/keypoints" \
    > "$runs/lifter.log" 2>&1
fi

for split in validation test; do
  "$bin" eval --model "$runs/lifter/model.ckpt" --data "$bench" --split "$split" \
    --json "$runs/$split.json" --cdf "$runs/$split-cdf.png" > "$runs/eval-$split.log" 2>&1
  tail -n 3 "$runs/eval-$split.log"
done
echo "model: $runs/lifter/model.ckpt"
