#!/usr/bin/env bash
# The main job on a set-up machine (scripts/setup.sh first): the daemon on the bundled default —
# the shipped model, replaying the held-out demo sequence that setup renders — serving on
# localhost, and the example client printing the poses it receives.
#
#   scripts/demo.sh            serve, print 60 poses, stop
#   DEMO_POSES=0 scripts/demo.sh   keep printing until Ctrl-C
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BUILD_DIR:-$repo/build}
poses=${DEMO_POSES:-60}
cd "$repo"

[ -x "$build/bin/ego3dposed" ] || { echo "demo: run scripts/setup.sh first (no $build/bin/ego3dposed)"; exit 1; }
[ -d demo/sequence/mav0 ] || { echo "demo: no demo/sequence; run scripts/setup.sh"; exit 1; }

# As the systemd unit does: OpenMP threads sleep at barriers rather than spin (docs/performance.md).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
log=$(mktemp)
# Its log goes to the terminal and to $log, where the wait below looks for this daemon's own
# "serving on" line: a second daemon already on port 7450 must not pass for this one.
"$build/bin/ego3dposed" --config config/ego3dpose.yaml > >(tee "$log") 2>&1 &
daemon=$!
trap 'kill -TERM $daemon 2>/dev/null; wait $daemon 2>/dev/null || true; rm -f "$log"' EXIT

# Model load and warm-up take a few seconds.
for _ in $(seq 1 300); do
  grep -q "serving on" "$log" && break
  kill -0 $daemon 2>/dev/null || { echo "demo: the daemon exited; see its log above"; exit 1; }
  sleep 0.1
done
grep -q "serving on" "$log" || { echo "demo: the daemon did not start serving within 30 s"; exit 1; }
python3 clients/python/ego3dpose_client.py --host 127.0.0.1 --port 7450 --count "$poses"
