#!/usr/bin/env bash
# The model of the held-out-motion benchmark (issue 34; docs/datasets.md "The unseen-motion
# benchmark", docs/results.md): nothing it learns from comes from the unseen split's takes.
#   scripts/train_heldout_model.sh     (on 2 cores: stage 1 ~2 h + looks ~2 h with --nproc 2, lifter ~15 min)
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
# 3. stage 1 continued on a stream of every look (config/train/heldout/stage1-looks.yaml);
# 4. the temporal lifter (config/train/heldout/lifter.yaml) on it, chosen on validation;
# 5. eval: test and unseen side by side (`--split test,unseen`), in each look.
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
# A run started in an earlier session and committed at its resume point (models/wip/README.md).
if [ ! -f "$stage1" ] && [ ! -f "$runs/stage1/last.ckpt" ] && [ -f "$repo/models/wip/heldout-stage1/stage1.ckpt" ]; then
  mkdir -p "$runs/stage1"
  cp "$repo/models/wip/heldout-stage1/"* "$runs/stage1/"
fi
if [ ! -f "$stage1" ]; then
  "$bin" train --config "$repo/config/train/heldout/stage1-scratch.yaml" --data "$bench" \
    --out "$runs/stage1" "${parallel[@]}" >> "$runs/stage1.log" 2>&1
fi
# The looks stage's resume point, when an earlier session committed one (models/wip/README.md).
looks_wip=$repo/models/wip/heldout-stage1-looks
if [ ! -f "$runs/stage1-looks/stage1.ckpt" ] && [ ! -f "$runs/stage1-looks/last.ckpt" ] &&
  { [ -f "$looks_wip/stage1.ckpt" ] || [ -f "$looks_wip/last.ckpt" ]; }; then
  mkdir -p "$runs/stage1-looks"
  cp "$looks_wip/"* "$runs/stage1-looks/"
fi
if [ ! -f "$runs/stage1-looks/stage1.ckpt" ]; then
  "$bin" train --config "$repo/config/train/heldout/stage1-looks.yaml" --data "$bench" \
    --out "$runs/stage1-looks" --init "$stage1" "${parallel[@]}" >> "$runs/stage1-looks.log" 2>&1
fi
stage1=$runs/stage1-looks/stage1.ckpt

model=$runs/lifter/model.ckpt
if [ ! -f "$model" ]; then
  mkdir -p "$runs/keypoints"
  "$bin" train --config "$repo/config/train/heldout/lifter.yaml" --data "$bench" \
    --out "$runs/lifter" --init "$stage1" --set data.keypoints_dir="$runs/keypoints" \
    > "$runs/lifter.log" 2>&1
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
