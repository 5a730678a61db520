#!/usr/bin/env bash
# The main job, on a freshly set-up machine (scripts/setup.sh first).
# Until the daemon exists this is the most useful thing the project does end to end: validate
# the shipped config and rig, and show what the network will see of each camera.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${BUILD_DIR:-$repo/build}/bin/ego3dpose
cd "$repo"
"$bin" --version
"$bin" config check --config config/ego3dpose.yaml
"$bin" rig show --rig config/rigs/glasses-kb-1024.yaml
