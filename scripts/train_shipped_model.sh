#!/usr/bin/env bash
# Reproduces the shipped model (docs/model-card.md, "training") from nothing. It is the held-out
# benchmark's model (scripts/train_heldout_model.sh): nothing it learns from comes from the unseen
# takes of config/synth/benchmark-heldout.yaml, so its unseen-motion figures are honest, and its
# stage 1 has seen every look (capsules, glTF meshes, MakeHuman people in clothes, photographs,
# camera effects). This script runs that one and copies its model to models/ego3dpose-lite.ckpt.
#   scripts/train_shipped_model.sh      (about 8 h of both cores from nothing: docs/model-card.md)
#   DATASETS=/big/disk RUNS=runs/heldout scripts/train_shipped_model.sh
# Every step is skipped when its output exists, and stage 1 resumes from its last epoch: run it
# again after a stop.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
runs=${RUNS:-$repo/runs/heldout}
RUNS=$runs "$repo/scripts/train_heldout_model.sh"
cp "$runs/lifter-looks2/model.ckpt" "$repo/models/ego3dpose-lite.ckpt"
echo "shipped: $repo/models/ego3dpose-lite.ckpt (update models/ego3dpose-lite.card.json: ctest shipped_model)"
