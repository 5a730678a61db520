#!/usr/bin/env bash
# Checks systemd/ego3dpose.service with systemd's own tools:
# - `systemd-analyze verify` must print nothing at all (it exits 0 on unknown keys and bad
#   values, only warning about them, so any output fails the test);
# - `systemd-analyze security --offline=yes` must score an exposure of at most 2.5 ("OK").
#   A reference camera+GPU daemon unit with the standard hardening set scores 3.5; our unit
#   scores 1.9 (1.8 before it needed writable IIO attributes in /sys), and the threshold catches a hardening option dropped by mistake.
# Usage: test_unit.sh UNIT DAEMON_BINARY
set -u
unit=$1
daemon=$2
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not installed"; exit 77; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The unit names the installed path; point it at the built binary so verify can check it.
sed "s|/usr/bin/ego3dposed|$daemon|" "$unit" > "$work/ego3dpose.service"

out=$(cd "$work" && systemd-analyze verify ./ego3dpose.service 2>&1)
rc=$?
if [ $rc -ne 0 ] || [ -n "$out" ]; then
  echo "systemd-analyze verify failed (rc=$rc):"
  echo "$out"
  exit 1
fi
echo "verify: clean"

out=$(cd "$work" && systemd-analyze security --offline=yes --threshold=25 ./ego3dpose.service 2>&1)
rc=$?
echo "$out" | tail -n 1
if [ $rc -ne 0 ]; then
  echo "systemd-analyze security: exposure above 2.5"
  echo "$out" | grep -E '✗' | head -n 20
  exit 1
fi
