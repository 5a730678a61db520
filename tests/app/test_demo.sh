#!/usr/bin/env bash
# scripts/demo.sh must wait for its own daemon: with something else already listening on the
# demo's port 7450 (a second daemon, say), the demo's daemon cannot bind, and the demo must say so
# and fail instead of printing the other server's poses.
# Usage: test_demo.sh REPO BUILD_DIR
set -u
repo=$1
build=$2
[ -d "$repo/demo/sequence/mav0" ] || { echo "no demo/sequence (scripts/setup.sh renders it)"; exit 77; }
work=$(mktemp -d)
# A stand-in for the other daemon: accepts on 7450 and sends nothing. If 7450 is taken already,
# whatever holds it plays that part.
python3 - "$work/ready" <<'PY' &
import socket, sys, time
s = socket.socket()
s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
try:
    s.bind(("127.0.0.1", 7450))
except OSError:
    open(sys.argv[1], "w").close()
    sys.exit(0)
s.listen(16)
open(sys.argv[1], "w").close()
time.sleep(60)
PY
holder=$!
trap 'kill $holder 2>/dev/null; rm -rf "$work"' EXIT
for _ in $(seq 1 50); do [ -f "$work/ready" ] && break; sleep 0.1; done

out=$(DEMO_POSES=3 BUILD_DIR="$build" timeout 60 "$repo/scripts/demo.sh" 2>&1)
rc=$?
if [ $rc -eq 0 ]; then
  echo "$out" | tail -n 20
  echo "FAIL: the demo succeeded with its own daemon unable to serve"
  exit 1
fi
echo "$out" | grep -q "demo: the daemon exited" ||
  { echo "$out" | tail -n 20; echo "FAIL: the demo did not say its daemon exited (rc $rc)"; exit 1; }
echo "the demo refused another server on 7450: ok"
