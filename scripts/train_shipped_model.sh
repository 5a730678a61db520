#!/usr/bin/env bash
# Reproduces the shipped model (docs/model-card.md, "training") from nothing: stage 1 is trained
# from scratch on a never-repeating stream of rendered frames, the temporal geometric lifter is
# trained on top of it, and the result is scored on validation and test.
#   scripts/train_shipped_model.sh               (about 3 h 50 min of both cores, ~5 GB of renders)
#   DATASETS=/big/disk RUNS=runs/shipped scripts/train_shipped_model.sh
# Steps (each skipped when its output exists; run it again after a stop and stage 1 resumes from
# its last epoch):
# 1. the fixed benchmark (config/synth/benchmark.yaml, seed 2027), for validation, the lifter's
#    real keypoints and the scores;
# 2. stage 1 from scratch with config/train/stage1-stream-scratch.yaml: 16,000 steps of batch 16
#    on frames rendered as it trains (the benchmark's config and seed, sequences beyond the
#    rendered ones), one warm-up and cosine schedule, a validation and a resume point after each
#    of its 10 epochs;
# 3. stage 1 continued on both looks with config/train/stage1-stream-mixed.yaml: 8,000 steps on
#    frames of the benchmark's plan rendered as it trains, half of the sequences with
#    human-looking mesh bodies (config/synth/mixed-bodies.yaml), half with capsules;
# 4. the temporal lifter (config/train/lifter.yaml: windows of 9 consecutive frames, simulated
#    keypoints with pose augmentation and stage 1's keypoints of every training frame, and of the
#    training frames of mesh-8k, the first 8,000 frames of the same plan with mesh bodies, chosen on
#    stage 1's mirror-averaged keypoints of the validation split: docs/model.md "Temporal
#    lifting", "Mirror averaging") on the new stage 1; 5. eval on validation and test.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
datasets=${DATASETS:-/work/datasets}
runs=${RUNS:-$repo/runs/shipped}
bench=$datasets/bench-27k
mesh=$datasets/mesh-8k
mkdir -p "$runs"

if [ ! -f "$bench/test.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark.yaml" --out "$bench" --frames 27000 --seed 2027
fi

stage1=$runs/stage1/stage1.ckpt
if [ ! -f "$stage1" ]; then
  # The same command resumes from $runs/stage1/last.ckpt when an earlier run stopped.
  "$bin" train --config "$repo/config/train/stage1-stream-scratch.yaml" --data "$bench" \
    --out "$runs/stage1" >> "$runs/stage1.log" 2>&1
fi

looks=$runs/stage1-mixed/stage1.ckpt
if [ ! -f "$looks" ]; then
  "$bin" train --config "$repo/config/train/stage1-stream-mixed.yaml" --data "$bench" \
    --out "$runs/stage1-mixed" --init "$stage1" >> "$runs/stage1-mixed.log" 2>&1
fi
stage1=$looks
if [ ! -f "$runs/lifter/model.ckpt" ]; then
  if [ ! -f "$mesh/test.txt" ]; then
    "$bin" synth --config "$repo/config/synth/mesh-bodies.yaml" --out "$mesh" --frames 8000 \
      --seed 2027 > "$runs/synth-mesh.log" 2>&1
  fi
  mkdir -p "$runs/keypoints"
  "$bin" keypoints --model "$stage1" --data "$bench" --split validation --threads 2 \
    --mirror-average --out "$runs/keypoints/validation.kpt" > "$runs/keypoints-validation.log" 2>&1
  "$bin" keypoints --model "$stage1" --data "$mesh" --split train --threads 2 \
    --mirror-average --out "$runs/keypoints/mesh-train.kpt" > "$runs/keypoints-mesh.log" 2>&1
  "$bin" train --config "$repo/config/train/lifter.yaml" --data "$bench" --out "$runs/lifter" \
    --set train.init_checkpoint="$stage1" --set data.keypoints_dir="$runs/keypoints" \
    --set "data.extra_train_keypoints=[$runs/keypoints/mesh-train.kpt]" > "$runs/lifter.log" 2>&1
fi

for split in validation test; do
  "$bin" eval --model "$runs/lifter/model.ckpt" --data "$bench" --split "$split" \
    --json "$runs/$split.json" --cdf "$runs/$split-cdf.png" > "$runs/eval-$split.log" 2>&1
  tail -n 3 "$runs/eval-$split.log"
done
echo "model: $runs/lifter/model.ckpt"
