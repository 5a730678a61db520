#!/usr/bin/env bash
# Trains variants of the lite preset on the fixed synthetic benchmark and evaluates each on its
# test split (docs/results.md, "The paper's comparisons"). Variants run one after the other; the
# configs use one thread, so two invocations side by side use both cores of a 2-core machine:
#   scripts/train_benchmark.sh full & scripts/train_benchmark.sh baseline &   # Table 3's ends
#   DATA=/path/bench-27k RUNS=runs/benchmark scripts/train_benchmark.sh b+ph b+sm
# Renders the benchmark first if DATA does not hold it (config/synth/benchmark.yaml, seed 2027).
# Each variant's config is config/train/benchmark/<variant>.yaml; the data set is DATA (--data).
# Extra training overrides: SET="train.stage2.lr=5e-4 train.loader_threads=0" (--set each).
# Variants with the same stage 1 (the same heatmap network, seed and data: b+ph and he+od have
# full's, b+sm has baseline's; bit-identical, docs/results.md) train only their stage 2 on it
# when that run's stage1.ckpt is in RUNS, unless SHARE_STAGE1=0.
# Two more kinds of row, on a variant's finished run in RUNS:
#   VARIANT+lifter   the geometric row: the shipped lifter recipe (config/train/lifter.yaml) on
#                    that run's stage 1, evaluated on validation and test (RUNS/VARIANT+lifter);
#   STAGE2_SEED=N    stage 2 again with seed N on the run's seed-1 stage 1 (RUNS/VARIANT-stage2-seedN):
#                    the run-to-run noise of stage 2.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
data=${DATA:-/work/datasets/bench-27k}
runs=${RUNS:-$repo/runs/benchmark}
[ $# -gt 0 ] || { echo "usage: $0 VARIANT[+lifter]..." >&2; exit 2; }

if [ ! -f "$data/test.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark.yaml" --out "$data" --frames 27000 --seed 2027
fi

# evaluate OUT SPLIT: OUT/eval-SPLIT.log, SPLIT.json and SPLIT-cdf.png of OUT/model.ckpt.
evaluate() {
  "$bin" eval --model "$1/model.ckpt" --data "$data" --split "$2" \
    --json "$1/$2.json" --cdf "$1/$2-cdf.png" > "$1/eval-$2.log" 2>&1
  tail -n 3 "$1/eval-$2.log"
}

for name in "$@"; do
  variant=${name%+lifter}
  config="$repo/config/train/benchmark/$variant.yaml"
  [ -f "$config" ] || { echo "no config for variant '$variant': $config" >&2; exit 2; }
  set_args=()
  if [ "$name" != "$variant" ]; then
    base="$runs/$variant/model.ckpt"
    [ -f "$base" ] || { echo "$name: train $variant first ($base is missing)" >&2; exit 2; }
    config="$repo/config/train/lifter.yaml"
    out="$runs/$name"
    set_args+=(--set "train.init_checkpoint=$base" --set "model.variant=$variant")
  elif [ -n "${STAGE2_SEED:-}" ]; then
    stage1="$runs/$variant/stage1.ckpt"
    [ -f "$stage1" ] || { echo "$name: train $variant first ($stage1 is missing)" >&2; exit 2; }
    out="$runs/$variant-stage2-seed$STAGE2_SEED"
    set_args+=(--set train.stages=stage2 --set "train.init_checkpoint=$stage1"
               --set "train.seed=$STAGE2_SEED")
  else
    out="$runs/$variant"
    case $variant in
      b+ph | he+od) stage1_of=full ;;
      b+sm) stage1_of=baseline ;;
      *) stage1_of= ;;
    esac
    if [ -n "$stage1_of" ] && [ "${SHARE_STAGE1:-1}" = 1 ] && [ -f "$runs/$stage1_of/stage1.ckpt" ]; then
      echo "$variant: stage 2 only, on $stage1_of's stage 1 ($runs/$stage1_of/stage1.ckpt)"
      set_args+=(--set train.stages=stage2 --set "train.init_checkpoint=$runs/$stage1_of/stage1.ckpt")
    fi
  fi
  for kv in ${SET:-}; do set_args+=(--set "$kv"); done
  mkdir -p "$out"
  echo "$name: training in $out (log: $out/train.log)"
  start=$(date +%s)
  "$bin" train --config "$config" --data "$data" --out "$out" "${set_args[@]}" > "$out/train.log" 2>&1
  echo "$(( $(date +%s) - start ))" > "$out/train_seconds"
  [ "$name" = "$variant" ] || evaluate "$out" validation
  evaluate "$out" test
done
