#!/usr/bin/env bash
# Before/after in one run: alternates two builds of `ego3dpose` on the same benchmark command,
# ROUNDS times each, and prints every "median ... per stereo pair" (bench model) or latency
# line (bench pipeline) with the binary that gave it, so noise shows as the spread of rounds.
#   bench/compare_binaries.sh OLD_BIN NEW_BIN ROUNDS bench model --preset lite --lifter
# Build the old one from an earlier commit, e.g.
#   git worktree add /tmp/old REV && cmake -S /tmp/old -B /tmp/old/build && cmake --build …
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: $0 OLD_BIN NEW_BIN ROUNDS SUBCOMMAND..." >&2
  exit 2
fi
old=$1 new=$2 rounds=$3
shift 3
for round in $(seq 1 "$rounds"); do
  for bin in "$old" "$new"; do
    label=$([ "$bin" = "$old" ] && echo before || echo after)
    "$bin" "$@" 2>&1 | grep -E "per stereo pair$|GEMM|latency:|poses out|heap:" |
      sed "s/^/round $round $label: /"
  done
done
