#!/usr/bin/env bash
# Regenerates docs/examples/weight-support-feedforward/: 003_52d394c4a6614df2.txt sec. 2.2's
# learning of the weight-support feed-forward on the simulated ABLE elbow, by the residual
# diagnosis of recorded runs (`exoctl model diagnose --support`):
#
#   1. a BC run is recorded and diagnosed: its error's line in the asked support is FFTF's;
#   2. an FFTF run with that term is recorded and diagnosed: its line in the angle is FFCM's;
#   3. an FFCM run with both is recorded and diagnosed, to report its error.
#
# The participant is daemon/tests/scenario_003.rs's: 60 deg reaches in 0.6 s with 2 s holds,
# 2.0 kg of forearm and 15 deg of misalignment against the identified 1.93 kg (m_eq) and
# 12 deg, the drive's cables a spring the model lacks, the angle 5 ms late. The recordings
# (3-4 MB each) are written to a temporary folder and not kept; each diagnosis's text is.
#
#   scripts/weight-support-feedforward.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT=docs/examples/weight-support-feedforward
RIG=config/rigs/able-elbow.toml
cargo build --release -q -p exoctl
EXOCTL=target/release/exoctl
RUNS=$(mktemp -d)
trap 'rm -rf "$RUNS"' EXIT
mkdir -p "$OUT"

h="sim.joints[elbow].human"
PARTICIPANT=(
    --set "$h.intent_stiffness_nm_per_rad=15" --set "$h.intent_damping_nm_s_per_rad=1"
    --set "$h.intent_deg=30" --set "$h.intent_centre_deg=-20" --set "$h.intent_profile=reach"
    --set "$h.intent_hz=0.19230769230769232" --set "$h.intent_move_s=0.6"
    --set "$h.intent_start_s=1" --set "sim.joints[elbow].start_deg=-50"
    --set "$h.mass_kg=2.0" --set "$h.misalignment_deg=15"
    --set "sim.joints[elbow].spring_nm_per_rad=1.0" --set "sim.joints[elbow].spring_preload_nm=0.3"
    --set "sim.joints[elbow].sensors.angle_delay_ms=5"
)

# The `key = value` lines of a diagnosis's output as --set overrides of the weight model.
overrides() {
    sed -n '/^# add to/,$p' "$1" | grep -v '^#' | grep -v '^feedforward_source' \
        | sed 's/ = /=/; s/^/joints[elbow].weight_support./' | sed 's/^/--set\n/'
}

record() { # law, output, extra --set pairs...
    local law=$1 out=$2
    shift 2
    "$EXOCTL" --rig "$RIG" sim run --law "$law" --for 30s --out "$out" "${PARTICIPANT[@]}" "$@" >/dev/null
}

diagnose() { # term, recording, extra --set pairs...
    local term=$1 data=$2
    shift 2
    "$EXOCTL" --rig "$RIG" model diagnose --support "$term" --data "$data" --from 3s \
        "${PARTICIPANT[@]}" "$@"
}

record weight-support-bc "$RUNS/bc.csv"
diagnose theoretical "$RUNS/bc.csv" | sed "s|$RUNS/||g" >"$OUT/1-bc.txt"
mapfile -t FFTF < <(overrides "$OUT/1-bc.txt")

record weight-support-fftf "$RUNS/fftf.csv" "${FFTF[@]}"
diagnose angle "$RUNS/fftf.csv" "${FFTF[@]}" | sed "s|$RUNS/||g" >"$OUT/2-fftf.txt"
mapfile -t FFCM < <(overrides "$OUT/2-fftf.txt")

record weight-support-ffcm "$RUNS/ffcm.csv" "${FFTF[@]}" "${FFCM[@]}"
diagnose angle "$RUNS/ffcm.csv" "${FFTF[@]}" "${FFCM[@]}" | sed "s|$RUNS/||g" >"$OUT/3-ffcm.txt"
echo "wrote $OUT/1-bc.txt, 2-fftf.txt, 3-ffcm.txt"
