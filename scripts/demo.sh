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
"$build/bin/ego3dposed" --config config/ego3dpose.yaml &
daemon=$!
trap 'kill -TERM $daemon 2>/dev/null; wait $daemon 2>/dev/null || true' EXIT

# The client waits for the daemon to come up (model load and warm-up take a few seconds).
for _ in $(seq 1 100); do
  if python3 - <<'PY' 2>/dev/null; then break; fi
import socket; socket.create_connection(("127.0.0.1", 7450), timeout=0.2).close()
PY
  kill -0 $daemon 2>/dev/null || { echo "demo: the daemon exited; see its log above"; exit 1; }
  sleep 0.2
done
python3 clients/python/ego3dpose_client.py --host 127.0.0.1 --port 7450 --count "$poses"
