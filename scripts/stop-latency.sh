#!/usr/bin/env bash
# Time from SIGTERM to exod's exit, for each [stop] behaviour, on the virtual elbow rig.
# The figure systemd/README.md promises (200 ms) is measured here, not in a test: tests on a
# loaded 2-core CI machine only check that exod exits before systemd's 5 s SIGKILL.
#
#   scripts/stop-latency.sh            # STOP_RUNS=10 runs per behaviour
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
RUNS=${STOP_RUNS:-10}
cargo build --release -q -p exo-daemon --bin exod
EXOD=target/release/exod

printf '| behaviour | runs | p50 (ms) | max (ms) |\n|---|---:|---:|---:|\n'
for behaviour in vent hold ramp; do
    times=()
    for run in $(seq "$RUNS"); do
        "$EXOD" --rig config/rigs/virtual-elbow.toml --quiet \
            --traj sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05 \
            --set "stop.behaviour=$behaviour" --set "name=stop-latency-$$-$run" 2>/dev/null &
        pid=$!
        sleep 2.5 # the sine is moving and the muscle pressurised
        start=$(date +%s%N)
        kill -TERM "$pid"
        wait "$pid"
        end=$(date +%s%N)
        times+=($(((end - start) / 1000000)))
    done
    sorted=($(printf '%s\n' "${times[@]}" | sort -n))
    printf '| %s | %d | %d | %d |\n' "$behaviour" "$RUNS" "${sorted[$((RUNS / 2))]}" "${sorted[-1]}"
done
