#!/usr/bin/env bash
# Fine-tunes the shipped model for another rig (docs/own-headset.md, "Fine-tune for your rig"):
#   1. renders a dataset through the rig (the benchmark's motion and subjects through RIG, or a
#      synth config SYNTH whose `rig:` is yours, or SYNTH's settings through RIG when both are
#      given: SYNTH=config/synth/mixed-bodies.yaml RIG=... renders both looks through your rig),
#   2. scores the shipped model on it as it is,
#   3. with STAGE1_EPOCHS > 0, continues stage 1 from the shipped weights on a stream of new
#      frames rendered through the rig (config/train/stage1-stream.yaml); by default stage 1 is
#      kept (on the second rig of docs/own-headset.md it added 0.1 mm test, 1.9 mm validation,
#      for 38 of the 47 minutes),
#   4. trains the geometric lifter again on the new stage 1's keypoints and the rig's rays
#      (config/train/lifter.yaml),
#   5. scores the result on the same splits.
# Every step resumes or is skipped when its output exists, so the same command continues a run.
#
#   RIG=config/rigs/my-rig.yaml DATA=/work/datasets/my-rig RUNS=runs/my-rig scripts/finetune_rig.sh
#   SYNTH=config/synth/benchmark-helmet.yaml DATA=/work/datasets/helmet-8k RUNS=runs/helmet \
#     scripts/finetune_rig.sh
#
# STAGE1_EPOCHS (default 0) epochs of 800 steps of batch 16 for stage 1; FRAMES (default 8000) for
# the rendered dataset; MODEL the model to start from; BIN the ego3dpose binary.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
if [ -n "${RIG:-}" ]; then
  synth=$(realpath "${SYNTH:-$repo/config/synth/benchmark.yaml}")
  rig=$(realpath "$RIG")
  synth_args=(--config "$synth" --rig "$rig")
  stream_args=(--set data.stream.synth_config="$synth" --set data.stream.rig="$rig")
  motion_args=(--set motion.synth_config="$synth" --set motion.rig="$rig")
else
  synth=$(realpath "${SYNTH:?RIG=your rig file, or SYNTH=a synth config whose rig is yours}")
  synth_args=(--config "$synth")
  stream_args=(--set data.stream.synth_config="$synth")
  motion_args=(--set motion.synth_config="$synth")
fi
data=${DATA:?DATA=the rig dataset folder (rendered when missing)}
runs=${RUNS:?RUNS=the output folder}
shipped=$(realpath "${MODEL:-$repo/models/ego3dpose-lite.ckpt}")
epochs=${STAGE1_EPOCHS:-0}
mkdir -p "$runs"
log() { echo "$(date +%T) $*" | tee -a "$runs/finetune.log"; }
seconds_since() { echo $(($(date +%s) - $1)); }
# score NAME MODEL: NAME-validation.json and NAME-test.json (kept when they exist), logged.
score() {
  for split in validation test; do
    if [ ! -f "$runs/$1-$split.json" ]; then
      "$bin" eval --model "$2" --data "$data" --split "$split" \
        --json "$runs/$1-$split.json" > "$runs/$1-$split.log" 2>&1
    fi
    log "$1 on $split: $(grep -m1 '^all' "$runs/$1-$split.log")"
  done
}

if [ ! -f "$data/test.txt" ]; then
  log "rendering ${FRAMES:-8000} frames (${synth_args[*]}) into $data"
  "$bin" synth "${synth_args[@]}" --out "$data" --frames "${FRAMES:-8000}" --seed 2027 \
    > "$runs/synth.log" 2>&1
fi
score before "$shipped"

start=$(date +%s)
stage1=$runs/stage1/stage1.ckpt
if [ "$epochs" = 0 ]; then
  stage1=$shipped  # the lifter alone learns the rig's rays
elif [ ! -f "$stage1" ]; then
  log "stage 1: $epochs x 800 steps from $shipped on frames rendered as ${synth_args[*]}"
  # The lifter keys as the shipped model's (config/train/lifter.yaml), so that its weights load;
  # stage 1 trains only the heatmap network, and the lifter is trained again below.
  "$bin" train --config "$repo/config/train/stage1-stream.yaml" --data "$data" \
    --out "$runs/stage1" --init "$shipped" "${stream_args[@]}" \
    --set train.stage1.niter="$epochs" --set model.lifter.history=8 \
    --set model.lifter.history_interval_s=0.0666667 --set model.lifter.mirror_average=true \
    >> "$runs/stage1.log" 2>&1
  echo $(($(seconds_since "$start"))) > "$runs/stage1/train_seconds"
fi
lifter_start=$(date +%s)
if [ ! -f "$runs/lifter/model.ckpt" ]; then
  log "lifter: keypoints of the new stage 1, then the lifter recipe on the rig's rays"
  mkdir -p "$runs/keypoints"
  "$bin" keypoints --model "$stage1" --data "$data" --split validation --threads 2 \
    --mirror-average --out "$runs/keypoints/validation.kpt" > "$runs/keypoints-validation.log" 2>&1
  "$bin" train --config "$repo/config/train/lifter.yaml" --data "$data" --out "$runs/lifter" \
    --init "$stage1" --set data.keypoints_dir="$runs/keypoints" \
    "${motion_args[@]}" > "$runs/lifter.log" 2>&1
  echo $(($(seconds_since "$lifter_start"))) > "$runs/lifter/train_seconds"
fi
score after "$runs/lifter/model.ckpt"
log "model: $runs/lifter/model.ckpt (stage 1 $(cat "$runs/stage1/train_seconds" 2>/dev/null || echo 0) s, lifter $(cat "$runs/lifter/train_seconds" 2>/dev/null || echo ?) s)"
