#!/usr/bin/env bash
# exod on an emulated EtherCAT segment, end to end:
#
#   tests/ethercat/run-emulated.sh RIG LAW SECONDS SUMMARY.json [EXOD_ARGS...]
#
# creates a veth pair, starts exo-ecat-sim on one end (it answers as the rig file's segment
# and simulates its [sim] plant), runs exod headless on the other end with the law LAW for
# SECONDS seconds and --summary-json SUMMARY.json, and removes what it created, also when
# interrupted. Needs root (veth, raw sockets) and iproute2.
#
# EXOD_ARGS go to exod (e.g. --set name=..., --traj ...). Without a --traj among them every
# joint follows the 0.05 Hz sine of 000_e3691d2c67c97e6f.txt (amplitude 12.5 deg about
# 17.5 deg).
#
# Environment:
#   EXO_BIN_DIR         directory of the exod and exo-ecat-sim binaries (default: build
#                       them with cargo build --release and use target/release)
#   EXO_ECAT_SIM_ARGS   more arguments for exo-ecat-sim, e.g. "--fault drop@2000:5"
#   EXO_ECAT_PCAP       capture the MainDevice's end of the pair into this pcapng file
#                       (needs dumpcap, from Debian's tshark)
set -euo pipefail

if (($# < 4)); then
    sed -n '2,9p' "$0" >&2
    exit 2
fi
RIG=$1 LAW=$2 SECONDS_TO_RUN=$3 SUMMARY=$4
shift 4
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
[[ -f $RIG ]] || { echo "run-emulated: no rig file $RIG" >&2; exit 2; }
[[ $SECONDS_TO_RUN =~ ^[0-9]+$ ]] || { echo "run-emulated: SECONDS must be a whole number (got $SECONDS_TO_RUN)" >&2; exit 2; }
[[ $EUID -eq 0 ]] || { echo "run-emulated: needs root (veth pair, raw sockets)" >&2; exit 2; }
command -v ip >/dev/null || { echo "run-emulated: needs ip (iproute2)" >&2; exit 2; }

if [[ -n ${EXO_BIN_DIR:-} ]]; then
    BIN=$EXO_BIN_DIR
else
    (cd "$ROOT" && cargo build --release -q --bin exod --bin exo-ecat-sim)
    BIN=$ROOT/target/release
fi

# Names unique to this run (at most 15 characters), so that runs may overlap.
MAIN_IF="exm$$"
SIM_IF="exs$$"
WORK=$(mktemp -d)
SIM_PID= CAPTURE_PID= EXOD_PID=

cleanup() {
    local status=$?
    trap - EXIT INT TERM
    [[ -n $SIM_PID ]] && kill "$SIM_PID" 2>/dev/null && wait "$SIM_PID" 2>/dev/null
    [[ -n $CAPTURE_PID ]] && kill "$CAPTURE_PID" 2>/dev/null && wait "$CAPTURE_PID" 2>/dev/null
    ip link del "$MAIN_IF" 2>/dev/null || true
    if ((status != 0)) && [[ -s $WORK/sim.log ]]; then
        echo "--- exo-ecat-sim:" >&2
        cat "$WORK/sim.log" >&2
    fi
    rm -rf "$WORK"
    exit "$status"
}
# An interrupt stops exod as SIGTERM does (it applies the stop behaviour and still writes
# its summary), then the EXIT trap removes the rest.
interrupted() {
    [[ -n $EXOD_PID ]] && kill -TERM "$EXOD_PID" 2>/dev/null && wait "$EXOD_PID" 2>/dev/null
    exit "$1"
}
trap cleanup EXIT
trap 'interrupted 130' INT
trap 'interrupted 143' TERM

ip link add "$MAIN_IF" type veth peer name "$SIM_IF"
for iface in "$MAIN_IF" "$SIM_IF"; do
    # No IPv6 chatter on a link that carries EtherCAT only.
    sysctl -q -w "net.ipv6.conf.$iface.disable_ipv6=1" 2>/dev/null || true
    ip link set dev "$iface" up
done

if [[ -n ${EXO_ECAT_PCAP:-} ]]; then
    command -v dumpcap >/dev/null || { echo "run-emulated: EXO_ECAT_PCAP needs dumpcap (tshark)" >&2; exit 2; }
    dumpcap -q -i "$MAIN_IF" -f "ether proto 0x88a4" -w "$EXO_ECAT_PCAP" 2>"$WORK/dumpcap.log" &
    CAPTURE_PID=$!
    for _ in $(seq 100); do
        grep -q "Capturing on" "$WORK/dumpcap.log" 2>/dev/null && break
        sleep 0.05
    done
fi

# A real segment answers in microseconds whatever the PC does: the emulator runs at a
# real-time priority (below exod's) so that the rest of the machine does not delay it.
PRIORITY=()
command -v chrt >/dev/null && PRIORITY=(chrt -f 70)
# shellcheck disable=SC2086 # EXO_ECAT_SIM_ARGS is a list of words
"${PRIORITY[@]}" "$BIN/exo-ecat-sim" --iface "$SIM_IF" --rig "$RIG" --set "bus.interface=$MAIN_IF" \
    ${EXO_ECAT_SIM_ARGS:-} >"$WORK/sim.out" 2>"$WORK/sim.log" &
SIM_PID=$!
for _ in $(seq 200); do
    grep -q "ready" "$WORK/sim.out" 2>/dev/null && break
    kill -0 "$SIM_PID" 2>/dev/null || { echo "run-emulated: exo-ecat-sim exited" >&2; exit 1; }
    sleep 0.05
done
grep -q "ready" "$WORK/sim.out" || { echo "run-emulated: exo-ecat-sim not ready after 10 s" >&2; exit 1; }

EXOD_ARGS=("$@")
if [[ " ${EXOD_ARGS[*]} " != *" --traj "* ]]; then
    # One sine per joint: the names are the `name` after each [[joints]] header.
    while read -r joint; do
        EXOD_ARGS+=(--traj "sine:joint=$joint,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05")
    done < <(awk '/^\[\[joints\]\]/ { want = 1; next }
                  want && /^name *=/ { gsub(/.*= *"|".*/, ""); print; want = 0 }' "$RIG")
fi

# In the background, so that a signal to this script is handled at once (bash runs traps
# only between commands, and `wait` is one).
"$BIN/exod" --rig "$RIG" --set "bus.interface=$MAIN_IF" --law "$LAW" \
    --for "${SECONDS_TO_RUN}s" --quiet --summary-json "$SUMMARY" "${EXOD_ARGS[@]}" &
EXOD_PID=$!
status=0
wait "$EXOD_PID" || status=$?
EXOD_PID=
exit "$status"
