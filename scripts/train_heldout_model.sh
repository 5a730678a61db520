#!/usr/bin/env bash
# The model of the held-out-motion benchmark (issue 34; docs/datasets.md "The unseen-motion
# benchmark", docs/results.md): nothing it learns from comes from the unseen split's takes.
#   scripts/train_heldout_model.sh     (on 2 cores: stage 1 ~3 h, looks ~3.5 h and ~50 min with
#                                        --nproc 2, the lifter ~15 min: about 8 h from nothing)
#   DATASETS=/big/disk RUNS=runs/heldout scripts/train_heldout_model.sh
# Each step is skipped when its output exists; run it again after a stop and stage 1 resumes from
# its last epoch (RUN/last.ckpt, written after each of its 10 epochs).
# 1. the benchmark (config/synth/benchmark-heldout.yaml, seed 2027: capsules) and the same plan
#    with mesh bodies (benchmark-heldout-mesh.yaml) and in every look (benchmark-heldout-looks.yaml:
#    MakeHuman people, photographs, camera effects), their first 8,000 frames, for validation, the
#    lifter's real keypoints and the scores;
# 2. stage 1 from scratch on a stream of the benchmark's training split
#    (config/train/heldout/stage1-scratch.yaml), two workers of one thread (NPROC, faster than one
#    process of two threads on 2 cores: docs/training.md);
# 3. stage 1 continued on a stream of every look (config/train/heldout/stage1-looks.yaml), then
#    5 more epochs on new sequences at a lower rate (stage1-looks2.yaml);
# 4. the temporal lifter (config/train/heldout/lifter.yaml) on it, reading down and the wearer's
#    height where it is told them (model.lifter.gravity_input, height_input), chosen on validation;
# 5. eval: test and unseen side by side (`--split test,unseen`), in each look, told nothing.
# The shipped model is this one (scripts/train_shipped_model.sh copies it).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
datasets=${DATASETS:-/work/datasets}
runs=${RUNS:-$repo/runs/heldout}
nproc=${NPROC:-2}
bench=$datasets/heldout-27k
mesh=$datasets/heldout-mesh-8k
looks=$datasets/heldout-looks-8k
mkdir -p "$runs"

if [ ! -f "$bench/unseen.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark-heldout.yaml" --out "$bench" --frames 27000 \
    --seed 2027 > "$runs/synth.log" 2>&1
fi
if [ ! -f "$mesh/unseen.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark-heldout-mesh.yaml" --out "$mesh" \
    --frames 8000 --seed 2027 > "$runs/synth-mesh.log" 2>&1
fi
if [ ! -f "$looks/unseen.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark-heldout-looks.yaml" --out "$looks" \
    --frames 8000 --seed 2027 > "$runs/synth-looks.log" 2>&1
fi

parallel=()
if [ "$nproc" -gt 1 ]; then parallel=(--nproc "$nproc" --set train.threads=1); fi
stage1=$runs/stage1/stage1.ckpt
if [ ! -f "$stage1" ]; then
  "$bin" train --config "$repo/config/train/heldout/stage1-scratch.yaml" --data "$bench" \
    --out "$runs/stage1" "${parallel[@]}" >> "$runs/stage1.log" 2>&1
fi
if [ ! -f "$runs/stage1-looks/stage1.ckpt" ]; then
  "$bin" train --config "$repo/config/train/heldout/stage1-looks.yaml" --data "$bench" \
    --out "$runs/stage1-looks" --init "$stage1" "${parallel[@]}" >> "$runs/stage1-looks.log" 2>&1
fi
if [ ! -f "$runs/stage1-looks2/stage1.ckpt" ]; then
  "$bin" train --config "$repo/config/train/heldout/stage1-looks2.yaml" --data "$bench" \
    --out "$runs/stage1-looks2" --init "$runs/stage1-looks/stage1.ckpt" "${parallel[@]}" \
    >> "$runs/stage1-looks2.log" 2>&1
fi
stage1=$runs/stage1-looks2/stage1.ckpt

model=$runs/lifter-looks2/model.ckpt
if [ ! -f "$model" ]; then
  mkdir -p "$runs/keypoints-looks2"
  "$bin" train --config "$repo/config/train/heldout/lifter.yaml" --data "$bench" \
    --out "$runs/lifter-looks2" --init "$stage1" --set data.keypoints_dir="$runs/keypoints-looks2" \
    --set model.lifter.gravity_input=true --set model.lifter.height_input=true \
    > "$runs/lifter-looks2.log" 2>&1
fi

"$bin" eval --model "$model" --data "$bench" --split validation --json "$runs/validation.json" \
  > "$runs/eval-validation.log" 2>&1
tail -n 1 "$runs/eval-validation.log"
for data in "$bench" "$mesh" "$looks"; do
  name=$(basename "$data")
  "$bin" eval --model "$model" --data "$data" --split test,unseen --json "$runs/$name.json" \
    > "$runs/eval-$name.log" 2>&1
  tail -n 3 "$runs/eval-$name.log"
done
echo "model: $model"
