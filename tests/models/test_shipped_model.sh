#!/usr/bin/env bash
# The shipped model still performs as its model card says: render a small held-out sample
# (models/<model>.card.json names the config, seed and size), evaluate the model on its test
# split and require MPJPE within 10% of the card's figure. Catches a corrupt weight file, a
# broken preprocessing or target path, or a renderer change that shifts the data.
#   tests/models/test_shipped_model.sh EGO3DPOSE_BIN MODEL_CKPT CARD_JSON
set -euo pipefail
bin=$1 model=$2 card=$3
repo=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

read -r config frames seed split expected tolerance < <(python3 - "$card" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["ci_sample"]
print(c["synth_config"], c["frames"], c["seed"], c["split"], c["mpjpe_mm"], c["tolerance"])
PY
)
"$bin" synth --config "$repo/$config" --out "$work/sample" --frames "$frames" --seed "$seed" \
  > "$work/synth.log" 2>&1 || { cat "$work/synth.log"; exit 1; }
"$bin" eval --model "$model" --data "$work/sample" --split "$split" --json "$work/eval.json" \
  > "$work/eval.log" 2>&1 || { cat "$work/eval.log"; exit 1; }
python3 - "$work/eval.json" "$expected" "$tolerance" <<'PY'
import json, sys
got = json.load(open(sys.argv[1]))["overall"]["mpjpe_mm"]
expected, tolerance = float(sys.argv[2]), float(sys.argv[3])
print(f"held-out sample MPJPE {got:.1f} mm; model card {expected:.1f} mm (tolerance {tolerance:.0%})")
if abs(got - expected) > tolerance * expected:
    sys.exit(f"MPJPE {got:.1f} mm is more than {tolerance:.0%} from the model card's {expected:.1f} mm")
PY
