#!/usr/bin/env bash
# Chapter 5 in simulation: run the SFSI scenarios through the ROS 2 node graph (ds-graph: the
# same nodes and parameters as scripts/ds_test.sh, in one process, lockstep; one bag each),
# then compare them with ds-analyze into docs/sfsi/ (creates .venv and installs everything
# first if needed). docs/sfsi.md shows the figures.
#
#   scripts/sfsi.sh [--out DIR]       default DIR: docs/sfsi
#
# Cases: the open-loop protocol of section 5.3.3 at 3 Hz, 0.1 g (rigid superstructure,
# superstructures 1 and 2, the paper's below and above 3 Hz: with the pile-soil gap both
# strokes lead the cap as structures above 3 Hz would, docs/sfsi.md), the free-vibration
# series (Fig. 5.10b) and the closed-loop DS with a 1-DOF (El Centro) and a 2-DOF (harmonic) superstructure.
# The open-loop protocol over the AMD's phase offset and the closed-loop DS over the DS
# controller's designs are sweeps of their own, in process (docs/sfsi.md):
#   ds-sweep config/sweeps/sfsi_phase.yaml --out docs/sfsi/phase_offset
#   ds-sweep config/sweeps/sfsi_ds_1dof_design.yaml --out docs/sfsi/design_1dof
#   ds-sweep config/sweeps/sfsi_ds_2dof_design.yaml --out docs/sfsi/design_2dof
# Runs go to runs/<timestamp>_<case>/ (scenario.yaml, bag/ with summary.md, ds-graph.log).
# Exit status: 0 if every test and analysis succeeded, 1 otherwise, 2 on bad arguments, 130
# interrupted (the running test's bag closed).
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
OUT="$REPO/docs/sfsi"
while [ $# -gt 0 ]; do
    case "$1" in
        --out) OUT="${2:-}"
               shift 2 || { echo "sfsi.sh: error: --out needs a directory" >&2; exit 2; } ;;
        -h|--help) sed -n '7,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "sfsi.sh: error: unknown argument '$1'" >&2; exit 2 ;;
    esac
done
[ -n "$OUT" ] || { echo "sfsi.sh: error: --out needs a directory" >&2; exit 2; }

# one test after the other through ds-graph (six tests through ds_test.sh's seven processes
# each took 367-670 s here, their start-up and a latency-bound loop; docs/benchmarks.md), each
# with ds_test.sh's deadline (`run_deadline`, 30 s after the test); then SIGTERM (ds-graph
# closes the bag), SIGKILL 10 s later. ds-graph
# runs in the background so that a Ctrl-C or SIGTERM here stops it at once, bag closed.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1   # see ds_test.sh
GRAPH=""
interrupted() {
    trap - INT TERM
    if [ -n "$GRAPH" ]; then
        kill -TERM "$GRAPH" 2>/dev/null || true
        wait "$GRAPH" 2>/dev/null || true
    fi
    echo "sfsi.sh: interrupted${RUN_DIR:+ (the last run: $RUN_DIR)}" >&2
    exit 130
}
trap interrupted INT TERM
declare -A RUN
for case in sfsi_rigid sfsi_superstructure1 sfsi_superstructure2 sfsi_free_vibration \
            sfsi_ds_1dof sfsi_ds_2dof; do
    scenario="$REPO/config/$case.yaml"
    if ! check="$(ds-run --check "$scenario" 2>&1)"; then
        echo "$check" | tail -n 3 >&2
        echo "sfsi.sh: $case refused" >&2
        exit 1
    fi
    read -r model clock duration _ <<< "$check"
    deadline="$(run_deadline "$model" "$clock" "$duration" 30)"
    new_run_dir "$case"
    cp "$scenario" "$RUN_DIR/scenario.yaml"
    timeout --kill-after=10 "$deadline" ds-graph "$RUN_DIR/scenario.yaml" \
        --bag "$RUN_DIR/bag" > "$RUN_DIR/ds-graph.log" 2>&1 &
    GRAPH=$!
    code=0
    wait "$GRAPH" || code=$?
    GRAPH=""
    if [ "$code" != 0 ]; then
        cat "$RUN_DIR/ds-graph.log" >&2
        why="exit status $code"
        [ "$code" = 124 ] || [ "$code" = 137 ] && why="its deadline of $deadline s expired"
        echo "sfsi.sh: $case failed ($why; log: $RUN_DIR/ds-graph.log)" >&2
        exit 1
    fi
    RUN[$case]="$RUN_DIR"
    echo "sfsi.sh: $case -> $RUN_DIR"
done

mkdir -p "$OUT"
ds-analyze "${RUN[sfsi_rigid]}" "${RUN[sfsi_superstructure1]}" "${RUN[sfsi_superstructure2]}" \
    --labels rigid "superstructure 1 (offset 329 deg)" "superstructure 2 (offset 27 deg)" \
    --no-frequencies --out "$OUT/open_loop"
ds-analyze "${RUN[sfsi_free_vibration]}" --labels "free-vibration series" --frequencies \
    --out "$OUT/free_vibration"
ds-analyze "${RUN[sfsi_rigid]}" "${RUN[sfsi_ds_2dof]}" \
    --labels "rigid (AMD held)" "DS: 2-DOF 2.5 Hz on the cap" --no-frequencies \
    --out "$OUT/closed_loop"
ds-analyze "${RUN[sfsi_ds_1dof]}" --labels "DS: 1-DOF 2.5 Hz, El Centro 0.2 g" \
    --no-frequencies --out "$OUT/ds_1dof"
for case in sfsi_ds_1dof sfsi_ds_2dof; do
    cp "${RUN[$case]}/bag/summary.md" "$OUT/${case#sfsi_}_summary.md"
done
# the time histories' samples stay with the runs (ds-analyze RUN writes them again): in the
# docs the figures, the CSR and free-vibration tables
rm -f "$OUT"/*/sfsi_time_histories.csv
echo "sfsi.sh: figures and tables in $OUT"
