#!/usr/bin/env bash
# Compare exod's wake latency with cyclictest's, in the same job on the same machine; and the
# EtherCAT cycle's round trip over a veth pair to an emulated segment (tests/ethercat).
#
#   sudo scripts/latency-bench.sh                   # 60 s cyclictest, then 60 s exod
#   sudo BENCH_SECONDS=5 scripts/latency-bench.sh   # quick try
#   sudo scripts/latency-bench.sh --cyclictest-only
#
# Needs ROOT: cyclictest -p 80 and exod both use SCHED_FIFO priority 80 and mlockall.
# The two runs are sequential, never parallel (they would compete for the CPUs).
# An absolute worst case means little on a VM; the ratio exod/cyclictest is the number.
#
# Environment:
#   BENCH_SECONDS  duration of each run in seconds (default 60)
#   BENCH_CPU      CPU for cyclictest; default: [rt] cpu of the rig, like exod; "" = unpinned
#   EXOD_BIN       daemon binary (default target/release/exod)
#   BENCH_DIR      where to keep the histogram, JSON and logs (default: a new temp dir)
#   HIST_US        cyclictest histogram range in us (default 20000; beyond = overflow)
#   BENCH_ETHERCAT 0 skips the EtherCAT run (default 1; needs ip and exo-ecat-sim)
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

RIG=config/rigs/virtual-elbow.toml
TRAJ=sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05
SECONDS_RUN=${BENCH_SECONDS:-60}
EXOD_BIN=${EXOD_BIN:-target/release/exod}
EXOCTL_BIN=${EXOCTL_BIN:-target/release/exoctl}
HIST_US=${HIST_US:-20000}
ONLY_CYCLICTEST=false
case ${1:-} in
    "") ;;
    --cyclictest-only) ONLY_CYCLICTEST=true ;;
    *) echo "usage: $0 [--cyclictest-only]   (see the comment at the top for env vars)" >&2; exit 2 ;;
esac

die() { echo "latency-bench: error: $*" >&2; exit 1; }
have() { command -v "$1" >/dev/null 2>&1; }

# [rt] cpu = N from the rig file (empty if absent).
rig_cpu() {
    awk '/^\[/ { in_rt = ($0 ~ /^\[rt\]/) }
         in_rt && /^cpu[ \t]*=/ { sub(/^cpu[ \t]*=[ \t]*/, ""); sub(/[ \t]*#.*/, ""); print; exit }' "$RIG"
}

# "p50 p99 max samples overflows" from a cyclictest --histfile (one thread).
# Bin i counts wake-ups with latency in [i, i+1) us; percentile = smallest bin whose
# cumulative count reaches ceil(q * samples); samples include the overflows.
hist_stats() {
    awk -v range="$HIST_US" '
        function pct(q,   need, c, i) {
            need = q * total; if (need > int(need)) need = int(need) + 1
            for (i = 1; i <= n; i++) { c += cnt[i]; if (c >= need) return bin[i] }
            return ">" range
        }
        /^# Max Latencies:/       { max = $4 + 0 }
        /^# Histogram Overflows:/ { ovf = $4 + 0 }
        /^[0-9]/                  { n++; bin[n] = $1 + 0; cnt[n] = $2 + 0; inrange += $2 }
        END {
            total = inrange + ovf
            if (total == 0) { print "n/a n/a n/a 0 0"; exit }
            print pct(0.50), pct(0.99), max, total, ovf
        }' "$1"
}

# json_get FILE a.b.c -> value as JSON text ("null" if absent); jq if present, else python3
json_get() {
    if have jq; then
        jq -c ".$2" "$1"
    else
        python3 -c 'import json, sys
d = json.load(open(sys.argv[1]))
for k in sys.argv[2].split("."): d = d.get(k) if isinstance(d, dict) else None
print(json.dumps(d))' "$1" "$2"
    fi
}

# Read one field of exod's summary; a missing field is an error.
summary() {
    local v
    v=$(json_get "$DIR/exod-summary.json" "$1") || die "cannot parse $DIR/exod-summary.json"
    [[ $v != null ]] || die "exod summary JSON has no field '$1' ($DIR/exod-summary.json)"
    echo "$v"
}

ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a ~ /^[0-9.]+$/ && b ~ /^[0-9.]+$/ && b > 0) printf "%.2f", a / b; else print "n/a" }'; }

# ---------------------------------------------------------------- checks first
[[ $EUID -eq 0 ]] || die "must run as root (SCHED_FIFO priority 80 and mlockall)"
[[ $SECONDS_RUN =~ ^[0-9]+$ && $SECONDS_RUN -gt 0 ]] || die "BENCH_SECONDS must be a positive integer, got '$SECONDS_RUN'"
have cyclictest || die "cyclictest not found (Debian: apt-get install rt-tests)"
[[ -f $RIG ]] || die "rig file $RIG not found"
if ! $ONLY_CYCLICTEST; then
    [[ -x $EXOD_BIN ]] || die "exod binary '$EXOD_BIN' not found or not executable;" \
        "build it with 'cargo build --release --bin exod --bin exoctl --bin exo-ecat-sim', set EXOD_BIN, or use --cyclictest-only"
    have jq || have python3 || die "need jq or python3 to read exod's summary JSON"
fi

CPU=${BENCH_CPU-$(rig_cpu)}
DIR=${BENCH_DIR:-$(mktemp -d /tmp/latency-bench.XXXXXX)}
mkdir -p "$DIR"

CYC_CMD=(cyclictest -m -p 80 -i 1000 -D "$SECONDS_RUN" -q ${CPU:+-a "$CPU"}
    --histogram="$HIST_US" --histfile="$DIR/cyclictest.hist")
BENCH_RIG=latency-bench-$$
EXOD_CMD=("$EXOD_BIN" --rig "$RIG" --law pid --traj "$TRAJ"
    --for "${SECONDS_RUN}s" --summary-json "$DIR/exod-summary.json")
IPC_SECONDS=$((SECONDS_RUN / 2 > 5 ? SECONDS_RUN / 2 : 5))
LAT_CMD=("$EXOCTL_BIN" --rig "$BENCH_RIG" latency --for "${IPC_SECONDS}s" --requests 500 --json)
STATUS_RUNS=50

# ---------------------------------------------------------------- cyclictest
echo "latency-bench: [1/4] ${CYC_CMD[*]}  (${SECONDS_RUN} s)" >&2
"${CYC_CMD[@]}" >"$DIR/cyclictest.log" 2>&1 || { cat "$DIR/cyclictest.log" >&2; die "cyclictest failed"; }
read -r C50 C99 CMAX CN COVF < <(hist_stats "$DIR/cyclictest.hist")

# ---------------------------------------------------------------- exod
E50="not run" E99="not run" EMAX="not run" ERT="not run" ECYC="not run"; ECELL="not run"
if ! $ONLY_CYCLICTEST; then
    echo "latency-bench: [2/4] ${EXOD_CMD[*]}  (${SECONDS_RUN} s)" >&2
    # Guard against a hang: SIGTERM (exod's clean stop) 30 s after --for should have ended it.
    if ! timeout --kill-after=5 $((SECONDS_RUN + 30)) "${EXOD_CMD[@]}" >"$DIR/exod.log" 2>&1; then
        tail -n 30 "$DIR/exod.log" >&2
        die "exod failed or timed out (full log: $DIR/exod.log)"
    fi
    [[ -s $DIR/exod-summary.json ]] || die "exod wrote no summary JSON ($DIR/exod-summary.json)"
    E50=$(summary wake_latency_us.p50)
    E99=$(summary wake_latency_us.p99)
    EMAX=$(summary wake_latency_us.max)
    ERT=$(summary rt)
    ECYC=$(summary cycles)
    ECELL="$ECYC cycles"
    [[ $ERT == true ]] || echo "latency-bench: WARNING: exod reports rt=$ERT; its numbers are not comparable" >&2
fi

# ---------------------------------------------------------------- IPC
# A third run: exod again, now with clients. State latency and command round trips seen by a
# subscriber, then the wall time of whole `exoctl status` invocations (process start included).
IPC_CMD=("$EXOD_BIN" --rig "$RIG" --law pid --traj "$TRAJ" --set "name=$BENCH_RIG"
    --for "$((IPC_SECONDS + 8))s" --summary-json "$DIR/exod-ipc-summary.json")
if ! $ONLY_CYCLICTEST && [[ -x $EXOCTL_BIN ]]; then
    echo "latency-bench: [3/4] ${IPC_CMD[*]} with ${LAT_CMD[*]}" >&2
    "${IPC_CMD[@]}" >"$DIR/exod-ipc.log" 2>&1 &
    exod_pid=$!
    sleep 2
    "${LAT_CMD[@]}" >"$DIR/ipc-latency.json" 2>"$DIR/ipc-latency.log" || true
    : >"$DIR/status-ms.txt"
    for _ in $(seq "$STATUS_RUNS"); do
        start=$(date +%s%N)
        "$EXOCTL_BIN" --rig "$BENCH_RIG" status >/dev/null 2>&1 || break
        echo $((($(date +%s%N) - start) / 1000)) >>"$DIR/status-ms.txt"
    done
    wait "$exod_pid" || echo "latency-bench: WARNING: the IPC run of exod failed ($DIR/exod-ipc.log)" >&2
fi

# ---------------------------------------------------------------- EtherCAT
# A fourth run: the 3-DOF rig on an emulated EtherCAT segment; its frames' round trip.
ECAT_RIG=config/rigs/upper-limb-pam-3dof-ethercat.toml
ECAT_CMD=(tests/ethercat/run-emulated.sh "$ECAT_RIG" pid "$SECONDS_RUN" "$DIR/exod-ethercat-summary.json"
    --set "name=latency-bench-ecat-$$")
R50="not run" R99="not run" RMAX="not run" W50="not run" W99="not run" WMAX="not run" RLOST="not run"
if ! $ONLY_CYCLICTEST && [[ ${BENCH_ETHERCAT:-1} != 0 ]]; then
    echo "latency-bench: [4/4] ${ECAT_CMD[*]}" >&2
    if EXO_BIN_DIR=$(dirname "$EXOD_BIN") "${ECAT_CMD[@]}" >"$DIR/exod-ethercat.log" 2>&1; then
        ecat() { json_get "$DIR/exod-ethercat-summary.json" "$1"; }
        R50=$(ecat bus.round_trip_us.p50) R99=$(ecat bus.round_trip_us.p99) RMAX=$(ecat bus.round_trip_us.max)
        W50=$(ecat wake_latency_us.p50) W99=$(ecat wake_latency_us.p99) WMAX=$(ecat wake_latency_us.max)
        RLOST="$(ecat bus.frames_lost) of $(ecat bus.cycles) frames lost"
    else
        echo "latency-bench: WARNING: the EtherCAT run failed ($DIR/exod-ethercat.log)" >&2
    fi
fi

# IPC figures, if exoctl ran.
ipc_field() { json_get "$DIR/ipc-latency.json" "$1" 2>/dev/null || echo "n/a"; }
status_quantile() { # $1 = 0.5 | 0.99 | 1: whole `exoctl status` wall time, us
    sort -n "$DIR/status-ms.txt" 2>/dev/null | awk -v q="$1" '{ v[NR] = $1 } END {
        if (NR == 0) { print "n/a"; exit } r = int(q * NR + 0.999999); if (r < 1) r = 1; print v[r] }'
}

# ---------------------------------------------------------------- report
cat <<EOF

## Wake latency, $(hostname), $(date -u '+%Y-%m-%d %H:%M UTC')

Kernel $(uname -r) ($(uname -v | grep -oE 'PREEMPT[_A-Z]*' | head -n 1 || true)), $(nproc) CPUs, ${SECONDS_RUN} s each, 1 kHz, SCHED_FIFO 80, run one after the other.

| | p50 (us) | p99 (us) | max (us) | samples |
|---|---:|---:|---:|---:|
| cyclictest | $C50 | $C99 | $CMAX | $CN ($COVF > ${HIST_US} us) |
| exod wake latency (rt=$ERT) | $E50 | $E99 | $EMAX | $ECELL |
| ratio exod / cyclictest | $(ratio "$E50" "$C50") | $(ratio "$E99" "$C99") | $(ratio "$EMAX" "$CMAX") | |

cyclictest percentiles are computed here from its 1 us histogram; exod's are its own (summary JSON).

EtherCAT, measured in a fourth run (the 3-DOF rig on exo-ecat-sim across a veth pair, ${SECONDS_RUN} s):

| | p50 (us) | p99 (us) | max (us) | |
|---|---:|---:|---:|---|
| LRW frame round trip, send to reply | $R50 | $R99 | $RMAX | $RLOST |
| exod wake latency in that run | $W50 | $W99 | $WMAX | |

IPC, measured in a third run of exod (${IPC_SECONDS} s of subscriber, then the status runs):

| | p50 (us) | p99 (us) | max (us) |
|---|---:|---:|---:|
| state sample, cycle deadline -> exoctl subscriber | $(ipc_field state.p50_us) | $(ipc_field state.p99_us) | $(ipc_field state.max_us) |
| command round trip in one exoctl process (Describe) | $(ipc_field command_round_trip.p50_us) | $(ipc_field command_round_trip.p99_us) | $(ipc_field command_round_trip.max_us) |
| whole \`exoctl status\` invocation, ${STATUS_RUNS} runs | $(status_quantile 0.5) | $(status_quantile 0.99) | $(status_quantile 1) |

Commands:

    ${CYC_CMD[*]}
    ${EXOD_CMD[*]}
    ${IPC_CMD[*]}
    ${LAT_CMD[*]}
    ${ECAT_CMD[*]}
    ${EXOCTL_BIN} --rig ${BENCH_RIG} status    (x ${STATUS_RUNS}, wall time each)

Raw data: $DIR
EOF
