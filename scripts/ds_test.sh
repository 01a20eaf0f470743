#!/usr/bin/env bash
# The main job: run a DS scenario through the ROS 2 node graph as separate processes, record a
# bag, and print the summary (creates .venv and installs everything first if needed).
#
#   scripts/ds_test.sh [scenario.yaml]        default: config/ds_default.yaml
#
# Results go to runs/<timestamp>_<scenario>/: bag/, one log per node, summary.md, plot.png,
# the scenario and the resolved parameters. Exit status: 0 if every node finished cleanly.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"

SCENARIO="${1:-$REPO/config/ds_default.yaml}"
if [ ! -f "$SCENARIO" ]; then
    echo "ds_test.sh: error: scenario file '$SCENARIO' not found (try config/*.yaml)" >&2
    exit 2
fi
NAME="$(basename "$SCENARIO" .yaml)"
RUN_DIR="$REPO/runs/$(date +%Y%m%d_%H%M%S)_$NAME"
mkdir -p "$RUN_DIR"
cp "$SCENARIO" "$RUN_DIR/scenario.yaml"
ARGS=(--ros-args --params-file "$RUN_DIR/scenario.yaml" -p with_recorder:=true)

# job control: each node in its own process group, so that it keeps its SIGINT handler (a
# non-interactive shell makes background commands ignore SIGINT) and Ctrl-C reaches this
# script, which stops the nodes in order
set -m
declare -A PIDS
start() {   # start <node> [extra ros args...]
    local node="$1"; shift
    "$node" "${ARGS[@]}" "$@" > "$RUN_DIR/$node.log" 2>&1 &
    PIDS[$node]=$!
}
wait_all() {   # wait_all <tenths of a second>: true once every node has exited
    local pid alive
    for _ in $(seq "$1"); do
        alive=0
        for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && return 0
        sleep 0.1
    done
    return 1
}
stop_all() {   # SIGINT, then SIGTERM, then SIGKILL for whatever is still running
    local sig pid
    for sig in INT TERM KILL; do
        wait_all 1 && return
        for pid in "${PIDS[@]}"; do kill -s "$sig" "$pid" 2>/dev/null || true; done
        wait_all 50 && return
    done
}
trap 'echo "ds_test.sh: interrupted, stopping the nodes" >&2; stop_all; exit 130' INT TERM

echo "ds_test.sh: scenario $SCENARIO -> $RUN_DIR (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
T0=$(date +%s.%N)
start recorder -p "recorder:output:=$RUN_DIR/bag"
start hydraulic_controller
start ds_controller
start signal_generator
start plant_sim

declare -A CODES
reap() {   # reap <node>: true once it has exited, its status in CODES
    local node="$1" code=0
    [ -n "${CODES[$node]+set}" ] && return 0
    kill -0 "${PIDS[$node]}" 2>/dev/null && return 1
    wait "${PIDS[$node]}" || code=$?
    CODES[$node]=$code
}

# the master ends the test; the others follow its end-of-test status. A node that exits early
# with an error (e.g. refused parameters) stops the run at once.
while ! reap plant_sim; do
    for node in "${!PIDS[@]}"; do
        if [ "$node" != plant_sim ] && reap "$node" && [ "${CODES[$node]}" != 0 ]; then
            echo "ds_test.sh: $node exited with status ${CODES[$node]} before the end of the" \
                 "test; stopping the others" >&2
            stop_all
            break 2
        fi
    done
    sleep 0.2
done
T1=$(date +%s.%N)
wait_all 100 || stop_all
STATUS=0
: > "$RUN_DIR/exit_codes.txt"
for node in recorder hydraulic_controller ds_controller signal_generator plant_sim; do
    reap "$node" || CODES[$node]="(still running after SIGKILL)"
    code=${CODES[$node]}
    echo "$node $code" >> "$RUN_DIR/exit_codes.txt"
    if [ "$code" != 0 ]; then
        STATUS=1
        echo "ds_test.sh: $node exited with status $code (log: $RUN_DIR/$node.log)" >&2
        { grep -v '\[INFO\]' "$RUN_DIR/$node.log" || true; } | tail -n 5 | sed 's/^/    /' >&2
    fi
done
WALL=$(python3 -c "print(f'{$T1 - $T0:.3f}')")
ds-report "$RUN_DIR" --wall-time "$WALL" || STATUS=1
exit $STATUS
