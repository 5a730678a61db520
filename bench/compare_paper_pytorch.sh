#!/usr/bin/env bash
# Issue 18's comparison in one run: the paper preset's stage 1 in our C++ (`ego3dpose bench model
# --preset paper --stage1-only`) against the same two networks in PyTorch from Python
# (bench/paper_stage1_pytorch.py, Debian's python3-torch), alternating ROUNDS times. Python runs
# twice per round: with glibc's default heap, and with the heap setting our executables use
# (core/heap.hpp, as a glibc tunable), to show what the heap alone is worth there.
#   bench/compare_paper_pytorch.sh [BIN] [ROUNDS] [THREADS]
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-$repo/build/bin/ego3dpose}
rounds=${2:-3}
threads=${3:-2}
python=${PYTHON:-/usr/bin/python3}
if ! "$python" -c "import torch" 2>/dev/null; then
  echo "$0: $python has no torch module: sudo apt-get install python3-torch" >&2
  exit 2
fi
heap="glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=536870912"
for round in $(seq 1 "$rounds"); do
  "$bin" bench model --preset paper --stage1-only --threads "$threads" --iterations 20 2>&1 |
    grep -E "per stereo pair$|GEMM" | sed "s/^/round $round c++: /"
  "$python" "$repo/bench/paper_stage1_pytorch.py" --threads "$threads" --iterations 20 |
    sed "s/^/round $round python: /"
  GLIBC_TUNABLES=$heap "$python" "$repo/bench/paper_stage1_pytorch.py" --threads "$threads" \
    --iterations 20 | sed "s/^/round $round python, our heap: /"
done
