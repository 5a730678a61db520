#!/usr/bin/env bash
# The installed service's config (cmake/Install.cmake derives it from config/ego3dpose.yaml):
# installed into a scratch DESTDIR, it must pass `ego3dpose config check`, the camera mode it names
# must be one its rig describes (the installed config once asked for 2560x960 with a 1024x1024 rig,
# so no frame could ever make a pose), and the daemon started on it as the unit starts it must
# reach a clear start-up result: on a machine without the camera, serving "no signal" while it
# retries /dev/video0, not a crash.
# Usage: test_installed_config.sh CMAKE BUILD_DIR
set -u
cmake=$1
build=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

DESTDIR="$work/root" "$cmake" --install "$build" > "$work/install.log" 2>&1 ||
  { cat "$work/install.log"; fail "cmake --install failed"; }
config=$(find "$work/root" -path '*/etc/ego3dpose/ego3dpose.yaml' | head -n 1)
[ -n "$config" ] || fail "no etc/ego3dpose/ego3dpose.yaml installed"
bin=$(dirname "$(find "$work/root" -path '*/bin/ego3dposed' | head -n 1)")
model=$(find "$work/root" -name 'ego3dpose-lite.ckpt' | head -n 1)
[ -x "$bin/ego3dpose" ] && [ -x "$bin/ego3dposed" ] || fail "binaries not installed"
[ -n "$model" ] || fail "the shipped model was not installed"
grep -q "source: v4l2_sbs" "$config" || fail "the installed config does not serve from cameras"

out=$("$bin/ego3dpose" config check --config "$config" 2>&1) || { echo "$out"; fail "config check refused the installed config"; }
echo "config check: ok"

# The mismatch it used to have is refused, naming both sizes and the rig.
sed 's/^  width: 2048/  width: 2560/; s/^  height: 1024/  height: 960/' "$config" > "$(dirname "$config")/mismatch.yaml"
out=$("$bin/ego3dpose" config check --config "$(dirname "$config")/mismatch.yaml" 2>&1)
rc=$?
[ $rc -eq 2 ] || { echo "$out"; fail "a 2560x960 camera with the 1024x1024 rig: exit $rc, want 2"; }
for part in "2560x960" "1024x1024" "glasses-kb-1024"; do
  echo "$out" | grep -q "$part" || { echo "$out"; fail "the refusal does not name '$part'"; }
done
echo "mismatch refused: ok"

# As the unit starts it (its ExecStart), with the model where this scratch install put it, no
# default ports and no VMC. Without /dev/video0 the daemon must keep running and say why.
if [ -e /dev/video0 ]; then
  echo "this machine has /dev/video0; the no-camera start-up is not checked"
  exit 0
fi
timeout -s TERM 8 "$bin/ego3dposed" --config "$config" --model "$model" --tcp-port 0 --json-port 0 \
  --websocket-port 0 --no-vmc > "$work/daemon.log" 2>&1
rc=$?
[ $rc -eq 124 ] || { tail -n 20 "$work/daemon.log"; fail "the daemon exited ($rc) instead of waiting for its camera"; }
grep -q "/dev/video0" "$work/daemon.log" || { tail -n 20 "$work/daemon.log"; fail "the log does not name /dev/video0"; }
grep -q "serving on" "$work/daemon.log" || { tail -n 20 "$work/daemon.log"; fail "the daemon did not start serving"; }
echo "daemon without its camera: serving, retrying /dev/video0: ok"
