#!/usr/bin/env bash
# Trains variants of the lite preset on the fixed synthetic benchmark and evaluates each on its
# test split (docs/results.md). Variants run one after the other; the configs use one thread, so
# two invocations side by side use both cores of a 2-core machine:
#   scripts/train_benchmark.sh full & scripts/train_benchmark.sh baseline &   # Table 3's ends
#   DATA=/path/bench-27k RUNS=runs/benchmark scripts/train_benchmark.sh b+ph b+sm
# Renders the benchmark first if DATA does not hold it (config/synth/benchmark.yaml, seed 2027).
# Each variant's config is config/train/benchmark/<variant>.yaml; the data set is DATA (--data).
# Extra training overrides: SET="train.stage2.lr=5e-4 train.loader_threads=0" (--set each).
# Variants with the same stage 1 (the same heatmap network, seed and data: b+ph and he+od have
# full's, b+sm has baseline's; bit-identical, docs/results.md) train only their stage 2 on it
# when that run's stage1.ckpt is in RUNS, unless SHARE_STAGE1=0.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${BIN:-$repo/build/bin/ego3dpose}
data=${DATA:-/work/datasets/bench-27k}
runs=${RUNS:-$repo/runs/benchmark}
[ $# -gt 0 ] || { echo "usage: $0 VARIANT..." >&2; exit 2; }

if [ ! -f "$data/test.txt" ]; then
  "$bin" synth --config "$repo/config/synth/benchmark.yaml" --out "$data" --frames 27000 --seed 2027
fi

for variant in "$@"; do
  config="$repo/config/train/benchmark/$variant.yaml"
  [ -f "$config" ] || { echo "no config for variant '$variant': $config" >&2; exit 2; }
  out="$runs/$variant"
  mkdir -p "$out"
  echo "$variant: training in $out (log: $out/train.log)"
  start=$(date +%s)
  set_args=()
  case $variant in
    b+ph | he+od) stage1_of=full ;;
    b+sm) stage1_of=baseline ;;
    *) stage1_of= ;;
  esac
  if [ -n "$stage1_of" ] && [ "${SHARE_STAGE1:-1}" = 1 ] && [ -f "$runs/$stage1_of/stage1.ckpt" ]; then
    echo "$variant: stage 2 only, on $stage1_of's stage 1 ($runs/$stage1_of/stage1.ckpt)"
    set_args+=(--set train.stages=stage2 --set "train.init_checkpoint=$runs/$stage1_of/stage1.ckpt")
  fi
  for kv in ${SET:-}; do set_args+=(--set "$kv"); done
  "$bin" train --config "$config" --data "$data" --out "$out" "${set_args[@]}" > "$out/train.log" 2>&1
  echo "$(( $(date +%s) - start ))" > "$out/train_seconds"
  "$bin" eval --model "$out/model.ckpt" --data "$data" --split test \
    --json "$out/test.json" --cdf "$out/test-cdf.png" > "$out/eval.log" 2>&1
  tail -n 3 "$out/eval.log"
done
