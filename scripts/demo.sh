#!/usr/bin/env bash
# The virtual elbow rig, live: builds the binaries, starts exod (the paper's PID following a
# 0.05 Hz sine) and exo-supervisor in the background, and shows them with `exoctl watch`.
# Ctrl-C (or the end of DEMO_FOR, default 60s) stops everything cleanly.
#
#   scripts/demo.sh                 # as root for real-time scheduling; otherwise rt: false
#   DEMO_FOR=30s scripts/demo.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

RIG=config/rigs/virtual-elbow.toml
TRAJ=sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05
FOR=${DEMO_FOR:-60s}

cargo build --release --quiet --bin exod --bin exo-supervisor --bin exoctl
bin=target/release
log=$(mktemp -d)
trap 'kill -TERM "${pids[@]}" 2>/dev/null; wait "${pids[@]}" 2>/dev/null; echo "logs: $log"' EXIT

pids=()
"$bin/exod" --rig "$RIG" --traj "$TRAJ" --for "$FOR" --quiet \
    --summary-json "$log/summary.json" 2>"$log/exod.log" &
pids+=($!)
"$bin/exo-supervisor" --rig "$RIG" 2>"$log/supervisor.log" &
pids+=($!)

# Wait until the daemon answers, then watch it until it ends (or Ctrl-C).
for _ in $(seq 100); do
    "$bin/exoctl" --rig virtual-elbow status >/dev/null 2>&1 && break
    sleep 0.1
done
# watch ends with exit 3 once exod has finished its run: that is the normal end here.
"$bin/exoctl" --rig virtual-elbow watch 2>/dev/null || true
wait "${pids[0]}" 2>/dev/null || true
echo "exod finished its run."
if [[ -s $log/summary.json ]]; then
    python3 - "$log/summary.json" <<'PY' || cat "$log/summary.json"
import json, sys
d = json.load(open(sys.argv[1]))
elbow = d["joints"][0]
print(f"{d['cycles']} cycles, rt: {d['rt']}, wake p99 {d['wake_latency_us']['p99']} us, "
      f"stop: {d['stop']['cause']}, elbow RMSE {elbow['rmse_deg']:.3f} deg")
PY
fi
