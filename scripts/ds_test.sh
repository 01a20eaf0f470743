#!/usr/bin/env bash
# The main job: run a DS scenario through the ROS 2 node graph as separate processes, record a
# bag, and print the summary (creates .venv and installs everything first if needed).
#
#   scripts/ds_test.sh [--plant sim|rig] [--rig HOST:PORT] [scenario.yaml]
#
#   scenario.yaml     default: config/ds_default.yaml
#   --plant sim       (default) plant_sim + hydraulic_controller, as the scenario says
#                     (lockstep or wall clock)
#   --plant rig       hardware_bridge in their place, every node on the wall clock, against
#                     the DAQ emulator started here on 127.0.0.1 (docs/daq_protocol.md) ...
#   --rig HOST:PORT   ... or against the real-time target at that address (no emulator)
#
# Results go to runs/<timestamp>_<scenario>/: bag/, one log per node, summary.md, plot.png,
# live_frf.* (the frf_analyzer's FRF against the target; sim in lockstep only), sfsi.*
# (ds-analyze's SFSI analysis, for a laminar_box scenario instead of live_frf),
# the scenario and the resolved parameters, exit_codes.txt (one line per node: name, exit status,
# and why it was stopped if it was). Exit status: 0 if every node finished cleanly, 1 if one
# failed or had to be stopped, 2 for bad arguments, 130 interrupted.
#
# Deadlines (nothing waits for ever): every node must have exited DS_TEST_POST_DEADLINE s
# (default 30) after the end of the test (the master's end-of-test status, or the recorder
# closing the bag, whichever comes first), and the whole run must end within DS_TEST_DEADLINE s
# (default: 180 s of start-up + the scenario's duration over the plant's slowest expected
# real-time factor + the post deadline). A node still running then gets SIGINT, SIGTERM, then
# SIGKILL, 5 s apart, and is named in exit_codes.txt; the run fails.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"

usage() { sed -n '5,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
PLANT=sim
RIG=
SCENARIO=
while [ $# -gt 0 ]; do
    case "$1" in
        --plant) PLANT="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --plant=*) PLANT="${1#*=}"; shift ;;
        --rig) RIG="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --rig=*) RIG="${1#*=}"; shift ;;
        -h|--help) usage; exit 0 ;;
        -*) echo "ds_test.sh: error: unknown option '$1'" >&2; usage >&2; exit 2 ;;
        *) [ -z "$SCENARIO" ] || { echo "ds_test.sh: error: one scenario only" >&2; exit 2; }
           SCENARIO="$1"; shift ;;
    esac
done
SCENARIO="${SCENARIO:-$REPO/config/ds_default.yaml}"
if [ "$PLANT" != sim ] && [ "$PLANT" != rig ]; then
    echo "ds_test.sh: error: --plant '$PLANT' is refused: allowed 'sim' or 'rig'" >&2
    exit 2
fi
if [ -n "$RIG" ]; then
    if [ "$PLANT" != rig ]; then
        echo "ds_test.sh: error: --rig needs --plant rig" >&2
        exit 2
    fi
    if ! [[ "$RIG" =~ ^[0-9]{1,3}(\.[0-9]{1,3}){3}:[0-9]{1,5}$ ]] || [ "${RIG##*:}" -lt 1 ] \
            || [ "${RIG##*:}" -gt 65535 ]; then
        echo "ds_test.sh: error: --rig '$RIG' is refused: allowed HOST:PORT, an IPv4" \
             "address and a port in [1, 65535]" >&2
        exit 2
    fi
fi
if [ ! -f "$SCENARIO" ]; then
    echo "ds_test.sh: error: scenario file '$SCENARIO' not found (try config/*.yaml)" >&2
    exit 2
fi
# the whole scenario checked before any node starts (every node's parameters, fs agreement,
# the VS design, the signals: what ds-run checks); its plant, clock and duration [s]
if ! CHECK="$(ds-run --check "$SCENARIO" 2>&1)"; then
    echo "ds_test.sh: scenario $SCENARIO refused, no node started:" >&2
    echo "$CHECK" | tail -n 3 >&2
    exit 2
fi
read -r MODEL CLOCK DURATION LOCATION <<< "$CHECK"
NAME="$(basename "$SCENARIO" .yaml)"
[ "$PLANT" = rig ] && NAME="${NAME}_rig"
new_run_dir "$NAME"
cp "$SCENARIO" "$RUN_DIR/scenario.yaml"
# the run's identity (64 random bits): every node drops a status of another run, and fails the
# test as cross-talk on one that would end it
RUN_ID="ds-$(od -An -N8 -tx1 /dev/urandom | tr -d ' \n')"
ARGS=(--ros-args --params-file "$RUN_DIR/scenario.yaml" -p with_recorder:=true
      -p "run_id:=$RUN_ID")
[ "$PLANT" = rig ] && CLOCK=wall
POST_DEADLINE="${DS_TEST_POST_DEADLINE:-30}"
DEADLINE="${DS_TEST_DEADLINE:-$(run_deadline "$MODEL" "$CLOCK" "$DURATION" "$POST_DEADLINE")}"
if [ "$PLANT" = sim ] && { [ "$MODEL" = laminar_box ] || [ "$CLOCK" = wall ]; }; then
    MASTER=plant_sim
    # no live FRF for the laminar box (ds-analyze makes its SFSI analysis after the test), nor
    # on the wall clock (one more reader of every frame: see the rig's case below)
    NODES=(recorder hydraulic_controller ds_controller signal_generator plant_sim)
elif [ "$PLANT" = sim ]; then
    MASTER=plant_sim
    # the frf_analyzer writes live_frf.* into the run directory; the master waits for it
    NODES=(recorder frf_analyzer hydraulic_controller ds_controller signal_generator plant_sim)
    ARGS+=(-p plant_sim:with_analyzer:=true -p "frf_analyzer:output:=$RUN_DIR")
else
    MASTER=hardware_bridge
    # no frf_analyzer here: its reader of every frame pushed the wall-clock loop of this 2-core
    # machine into trips (3 of 3 runs); ds-analyze on the bag gives the same numbers afterwards
    NODES=(recorder ds_controller signal_generator hardware_bridge)
    ARGS+=(-p clock:=wall -p "hardware_bridge:rig_description:=$RUN_DIR/scenario.yaml")
fi

# on the wall clock the loop's processes run at real-time priority (SCHED_FIFO at
# DS_TEST_RT_PRIORITY, default 20; 0: off) where this user may set it, as on a rig's control
# PC: on this 2-vCPU machine it took the rig runs of the default scenario from 4 of 6 to 13 of 14.
# With the DS filter on the rig's target the command path is not in the graph: only the
# emulated target and the bridge (which must read every frame: starved for 0.5 s beside a test
# suite, its frame_timeout tripped) run at real-time priority; with the DS controller as well,
# the recorder starved (2106 of 4608 frames lost in 1 of 3 runs)
# one BLAS thread per node: OpenBLAS's worker spins while it waits for work, and at real-time
# priority it kept the other threads (of the loop, the recorder, the script) off both cores for
# minutes (2026-12-21: wall-clock runs with the discrete design hung at start-up); the loop's
# matrices are small enough for one thread
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
RT=()
RT_PRIORITY="${DS_TEST_RT_PRIORITY:-20}"
LOOP_NODES=" plant_sim hydraulic_controller ds_controller hardware_bridge "
if [ "$PLANT" = rig ] && [ "$LOCATION" = target ]; then
    LOOP_NODES=" hardware_bridge "
fi
if [ "$CLOCK" = wall ] && [ "$RT_PRIORITY" != 0 ]; then
    if chrt -f "$RT_PRIORITY" true 2>/dev/null; then
        RT=(chrt -f "$RT_PRIORITY")
        WHICH="the loop's processes"
        [ "$LOOP_NODES" = " hardware_bridge " ] && \
            WHICH="the emulated target (the DS filter runs on it) and the bridge"
        echo "ds_test.sh: $WHICH at real-time priority (SCHED_FIFO $RT_PRIORITY)"
    else
        echo "ds_test.sh: note: no real-time priority for this user (chrt -f $RT_PRIORITY" \
             "refused); the wall-clock loop runs at normal priority" >&2
    fi
fi

# job control: each node in its own process group, so that it keeps its SIGINT handler (a
# non-interactive shell makes background commands ignore SIGINT) and Ctrl-C reaches this
# script, which stops the nodes in order
set -m
declare -A PIDS
export DS_TESTBED_SUPERVISED=1     # a node gets SIGTERM if this script dies (prctl PDEATHSIG)
start() {   # start <node> [extra ros args...]
    local node="$1" rt=() enclave=(); shift
    [[ "$LOOP_NODES" == *" $node "* ]] && rt=("${RT[@]}")
    # DDS-Security (a ROS install whose Fast DDS has it): each node in its own enclave of
    # config/sros2/policy.xml (docs/ros_notes.md section 8)
    [ "${ROS_SECURITY_ENABLE:-}" = true ] && enclave=(--enclave "/ds_testbed/$node")
    "${rt[@]}" "$node" "${ARGS[@]}" "${enclave[@]}" "$@" > "$RUN_DIR/$node.log" 2>&1 &
    PIDS[$node]=$!
}
running() {   # running <pid>: the process exists and is not a zombie (exited, not yet reaped:
    # kill -0 succeeds on one, and in a trap handler bash may not have reaped it yet)
    local stat
    kill -0 "$1" 2>/dev/null && read -r stat < "/proc/$1/stat" 2>/dev/null || return 1
    stat=${stat##*) }
    [ "${stat%% *}" != Z ]
}
wait_all() {   # wait_all <tenths of a second>: true once every node has exited
    local pid alive
    for _ in $(seq "$1"); do
        alive=0
        for pid in "${PIDS[@]}"; do running "$pid" && alive=1; done
        [ "$alive" = 0 ] && return 0
        sleep 0.1
    done
    return 1
}
declare -A STOPPED   # node -> the signal that had to be sent to it
stop_all() {   # SIGINT, then SIGTERM, then SIGKILL, 5 s apart, for whatever is still running
    local sig node
    for sig in INT TERM KILL; do
        wait_all 1 && return
        for node in "${!PIDS[@]}"; do
            if running "${PIDS[$node]}"; then
                STOPPED[$node]=$sig
                kill -s "$sig" "${PIDS[$node]}" 2>/dev/null || true
            fi
        done
        wait_all 50 && return
    done
    return 0   # what even SIGKILL left is named by write_codes; never an exit by set -e here
}
declare -A CODES
reap() {   # reap <node>: true once it has exited, its status in CODES
    local node="$1" code=0
    [ -n "${CODES[$node]+set}" ] && return 0
    running "${PIDS[$node]}" && return 1
    wait "${PIDS[$node]}" || code=$?
    CODES[$node]=$code
}
HUNG_WHY=""   # set when a deadline expired: what the stopped nodes were late for
write_codes() {   # exit_codes.txt: "<node> <status> [note]" for every node started
    local node note
    : > "$RUN_DIR/exit_codes.txt"
    for node in "${NODES[@]}"; do
        [ -n "${PIDS[$node]+set}" ] || continue
        reap "$node" || CODES[$node]=running
        note=""
        if [ -n "${STOPPED[$node]+set}" ]; then
            note="stopped by SIG${STOPPED[$node]}${HUNG_WHY:+: hung, $HUNG_WHY}"
        elif grep -q "teardown hung for\|^Timeout (0:" "$RUN_DIR/$node.log" 2>/dev/null; then
            note="teardown hung after the test; ended by its own watchdog"
        fi
        echo "$node ${CODES[$node]}${note:+ $note}" >> "$RUN_DIR/exit_codes.txt"
    done
}
interrupted() {
    trap - INT TERM    # a second Ctrl-C ends the script at once
    # best effort, always to the end and exit 130: nothing failing on the way may end it
    # through set -e (in the suite over 4 workers the run twice ended with status 1 here,
    # before exit_codes.txt was written; the failing command was not pinned down)
    set +e
    echo "ds_test.sh: interrupted, stopping the nodes" >&2
    stop_all
    write_codes
    # the summary of what was recorded, marked interrupted (its verdict: not judged)
    if [ -f "$RUN_DIR/bag/metadata.yaml" ]; then
        ds-report "$RUN_DIR" --interrupted 2>&1 | tail -n 1 || true
    fi
    exit 130
}
trap interrupted INT TERM
# whatever ends this script, no node outlives it
kill_left() {
    local node
    for node in "${!PIDS[@]}"; do
        [ -n "${CODES[$node]+set}" ] || kill -s KILL "${PIDS[$node]}" 2>/dev/null || true
    done
}
trap kill_left EXIT

echo "ds_test.sh: scenario $SCENARIO -> $RUN_DIR (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, run id $RUN_ID)"
if [ "$PLANT" = rig ] && [ -z "$RIG" ]; then
    # the rig's side first: the DAQ emulator on an ephemeral port of this machine, over an
    # authenticated link as a rig's (a key of this run, readable by its owner only)
    (umask 077 && od -An -N32 -tx1 /dev/urandom | tr -d ' \n' > "$RUN_DIR/link.key")
    ARGS+=(-p "hardware_bridge:link_key_file:=$RUN_DIR/link.key")
    "${RT[@]}" daq_emulator "$RUN_DIR/scenario.yaml" --port 0 --port-file "$RUN_DIR/daq_port" \
        --record "$RUN_DIR/daq_emulator.npz" --key-file "$RUN_DIR/link.key" \
        > "$RUN_DIR/daq_emulator.log" 2>&1 &
    PIDS[daq_emulator]=$!
    NODES+=(daq_emulator)
    for _ in $(seq 300); do
        [ -s "$RUN_DIR/daq_port" ] || ! running "${PIDS[daq_emulator]}" && break
        sleep 0.1
    done
    if [ ! -s "$RUN_DIR/daq_port" ]; then
        echo "ds_test.sh: the DAQ emulator did not start (log: $RUN_DIR/daq_emulator.log)" >&2
        sed 's/^/    /' "$RUN_DIR/daq_emulator.log" >&2
        stop_all
        exit 1
    fi
    RIG="127.0.0.1:$(cat "$RUN_DIR/daq_port")"
fi
[ "$PLANT" = rig ] && ARGS+=(-p "hardware_bridge:rig_host:=${RIG%:*}"
                             -p "hardware_bridge:rig_port:=${RIG##*:}")
[ "$PLANT" = rig ] && echo "ds_test.sh: plant rig: hardware_bridge -> $RIG"
T0=$(date +%s.%N)
start recorder -p "recorder:output:=$RUN_DIR/bag"
for node in "${NODES[@]}"; do
    case "$node" in recorder|daq_emulator) ;; *) start "$node" ;; esac
done
set +m   # every node has its process group; no job-control notices ("[1] Interrupt ...")

# the master ends the test; the others follow its end-of-test status. A node that exits early
# with an error (e.g. refused parameters) stops the run at once. Nothing waits past a deadline.
ended() {   # true once the test is over: the master's end-of-test status or the bag closed
    reap "$MASTER" || grep -q 'end of test: ' "$RUN_DIR/$MASTER.log" 2>/dev/null || \
        grep -q 'bag closed: ' "$RUN_DIR/recorder.log" 2>/dev/null
}
START=$SECONDS
END_AT=
FAILED=        # a node that exited with an error before the end of the test
while ! wait_all 2; do
    for node in "${!PIDS[@]}"; do
        # a refusal (2) stops the run at once; so does any other error exit before the end of
        # the test, but the master's: the others follow its end-of-test status
        if reap "$node" && [ "${CODES[$node]}" != 0 ] && { [ "${CODES[$node]}" = 2 ] || \
                { [ -z "$END_AT" ] && [ "$node" != "$MASTER" ]; }; }; then
            FAILED=$node
            stop_all
            break 2
        fi
    done
    [ -z "$END_AT" ] && ended && END_AT=$SECONDS && T1=$(date +%s.%N)
    if [ -n "$END_AT" ] && [ $((SECONDS - END_AT)) -ge "$POST_DEADLINE" ]; then
        HUNG_WHY="still running ${POST_DEADLINE} s after the end of the test"
    elif [ $((SECONDS - START)) -ge "$DEADLINE" ]; then
        HUNG_WHY="the run's deadline of ${DEADLINE} s expired (DS_TEST_DEADLINE)"
    fi
    if [ -n "$HUNG_WHY" ]; then
        echo "ds_test.sh: $HUNG_WHY; stopping what is left" >&2
        stop_all
        break
    fi
done
T1=${T1:-$(date +%s.%N)}
write_codes
if [ -z "$FAILED" ]; then   # a refusal the loop did not see before the others had exited too
    for node in "${NODES[@]}"; do
        [ "${CODES[$node]:-}" = 2 ] && FAILED=$node && break
    done
fi
# a test that the master ended as failed: its reason, in the master's words, is the run's one
# reason (the master and the node it names exit 1 with the test; that is not a second reason)
TEST_FAILED=
[ -z "$FAILED" ] && TEST_FAILED="$(sed -n 's/^.*\]: end of test: failed: //p' \
    "$RUN_DIR/$MASTER.log" 2>/dev/null | head -n1)"
FAILED_WITH_TEST=()
reason() {   # the last lines of a node's log that are not INFO
    { grep -v '\[INFO\]\|^Failed to publish log message to rosout' "$RUN_DIR/$1.log" || true; } \
        | tail -n "${2:-5}" | sed 's/^/    /' >&2
}
STATUS=0
STOPPED_BY_US=()
for node in "${NODES[@]}"; do
    code=${CODES[$node]}
    if [ -n "${STOPPED[$node]+set}" ] && [ -n "$HUNG_WHY" ]; then
        STATUS=1
        echo "ds_test.sh: $node hung (${HUNG_WHY}): stopped by SIG${STOPPED[$node]}," \
             "status $code (log: $RUN_DIR/$node.log)" >&2
    elif [ -n "$FAILED" ] && [ "$node" != "$FAILED" ] && [ -n "${STOPPED[$node]+set}" ]; then
        STOPPED_BY_US+=("$node")        # stopped because $FAILED failed: not a reason
        continue
    elif [ -n "$FAILED" ] && [ "$node" = "$FAILED" ]; then
        STATUS=1
        continue                        # its reason comes last, below
    elif [ -n "$TEST_FAILED" ] && [ "$code" = 1 ] && { [ "$node" = "$MASTER" ] || \
            [ "$node" = "${TEST_FAILED%%:*}" ]; }; then
        STATUS=1
        FAILED_WITH_TEST+=("$node")
        continue                        # the test's reason comes last, below
    elif [ "$code" = 0 ]; then
        grep -q "teardown hung for" "$RUN_DIR/$node.log" && echo "ds_test.sh: warning:" \
            "$node's teardown hung after the test; its watchdog ended it (log:" \
            "$RUN_DIR/$node.log)" >&2
        continue
    elif [ "$node" = frf_analyzer ] && [ "$code" = 1 ]; then
        # an analysis that could not be made does not fail the test: say so
        echo "ds_test.sh: warning: frf_analyzer made no live analysis (log:" \
             "$RUN_DIR/$node.log)" >&2
    else
        STATUS=1
        echo "ds_test.sh: $node exited with status $code (log: $RUN_DIR/$node.log)" >&2
    fi
    reason "$node"
done
[ "$PLANT" = rig ] && [ -f "$RUN_DIR/daq_emulator.log" ] && \
    grep -h '^daq_emulator: \(record played\|stopped\)' "$RUN_DIR/daq_emulator.log" || true
WALL=$(python3 -c "print(f'{$T1 - $T0:.3f}')")
if [ -z "$FAILED" ] || { [ "${CODES[$FAILED]}" != 2 ] && [ -f "$RUN_DIR/bag/metadata.yaml" ]; }; then
    # the live analysis first: ds-report's last line is the verdict on the test
    [ -f "$RUN_DIR/live_frf.md" ] && { echo "live analysis (frf_analyzer, $RUN_DIR/live_frf.md):";
        grep '^- ' "$RUN_DIR/live_frf.md" | grep -v '^- WARNING' || true; }  # ds-report warns
    ds-report "$RUN_DIR" --wall-time "$WALL" || STATUS=1
fi
if [ -n "$FAILED" ]; then
    # the one reason, last: the node that failed, in its own words
    [ ${#STOPPED_BY_US[@]} -gt 0 ] && echo "ds_test.sh: stopped ${STOPPED_BY_US[*]}" >&2
    echo "ds_test.sh: $FAILED exited with status ${CODES[$FAILED]} before the end of the test" \
         "(log: $RUN_DIR/$FAILED.log):" >&2
    reason "$FAILED" 3
    [ "${CODES[$FAILED]}" = 2 ] && exit 2
    exit 1
fi
if [ -n "$TEST_FAILED" ]; then
    names="$(printf '%s, ' "${FAILED_WITH_TEST[@]}")"
    names="${names%, }"
    echo "ds_test.sh: the test failed (${names:+$names exited with status 1; }logs in" \
         "$RUN_DIR):" >&2
    echo "    $TEST_FAILED" >&2
    exit 1
fi
if [ "$MODEL" = laminar_box ] && [ "$STATUS" = 0 ]; then
    # the SFSI analysis of the bag (CSR profile, ring-downs, histories): a failure is a warning
    ds-analyze "$RUN_DIR" > "$RUN_DIR/ds-analyze.log" 2>&1 && \
        echo "SFSI analysis: $RUN_DIR/sfsi.md" || \
        echo "ds_test.sh: warning: ds-analyze failed (log: $RUN_DIR/ds-analyze.log)" >&2
fi
exit $STATUS
