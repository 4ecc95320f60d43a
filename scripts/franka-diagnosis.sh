#!/usr/bin/env bash
# Regenerates docs/examples/franka-diagnosis/: `exoctl model diagnose` of the Franka Emika
# Panda's excitation run (../shared/data/franka/, Gaz et al. 2019) against the published
# rigid-body model (config/models/franka-panda.toml, held at its values) with viscous and
# Coulomb friction and an offset fitted per joint. One report folder for joint 7, and a
# table of what each joint's diagnosis finds (README.md there is written by hand around it).
#
#   scripts/franka-diagnosis.sh [DATA_DIR]      # default ../shared/data/franka
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
DATA=${1:-../shared/data/franka}/exciting_traj_1.csv
OUT=docs/examples/franka-diagnosis
cargo build --release -q -p exoctl
EXOCTL=target/release/exoctl
mkdir -p "$OUT"
for j in 1 2 3 4 5 6 7; do
    spec="$OUT/joint$j.toml"
    cat >"$spec" <<SPEC
# The Panda's joint $j: measured torque against the published chain and fitted friction.
target = "tau$j"
declared = ["rigid_body", "viscous_friction", "coulomb_friction", "offset"]
rig = "../../../config/models/franka-panda.toml"
joint = $j

[channels]
q = ["q1", "q2", "q3", "q4", "q5", "q6", "q7"]
dq = ["dq1", "dq2", "dq3", "dq4", "dq5", "dq6", "dq7"]
SPEC
    report=()
    [[ $j == 7 ]] && report=(--report "$OUT/joint7")
    "$EXOCTL" model diagnose --data "$DATA" --spec "$spec" --json "${report[@]}" >"$OUT/joint$j.json"
    "$EXOCTL" model diagnose --data "$DATA" --spec "$spec" >"$OUT/joint$j.txt"
done
