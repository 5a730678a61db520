#!/usr/bin/env bash
# A short `ego3dpose soak`: the daemon survives every kind of injected fault, its client never
# has to reconnect, poses keep coming, and it stops cleanly (the command fails otherwise).
#   tests/app/test_soak_smoke.sh EGO3DPOSE_BIN MODEL_CKPT
set -euo pipefail
bin=$1 model=$2
report=$(mktemp)
trap 'rm -f "$report"' EXIT
"$bin" soak --duration 16 --fault-every 2.5 --model "$model" --report "$report" > /dev/null
python3 - "$report" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print(f"soak smoke: {r['faults_injected']} faults, {r['poses_received']} poses "
      f"({r['poses_after_last_fault']} after the last fault), "
      f"{r['client_reconnects']} reconnects, {r['no_signal_statuses']} no-signal statuses")
assert r["faults_injected"] >= 5, "every kind of fault must have been injected once"
assert r["client_reconnects"] == 0, "the client had to reconnect"
assert r["poses_received"] > 50, "too few poses reached the client"
# Every fault kind came before the last one (a clock jump among them): serving must resume.
assert r["poses_after_last_fault"] > 10, "no poses after the last fault: not recovered"
assert r["no_signal_statuses"] > 0, "the unplug was not reported as no_signal"
assert r["daemon_exit_code"] == 0
PY
