#!/usr/bin/env bash
# Soak: run the default scenario N times in a row through scripts/ds_test.sh and count how the
# runs ended (creates .venv and installs everything first if needed).
#
#   scripts/soak.sh N [--plant sim|rig] [--clock lockstep|wall] [--scenario FILE]
#
#   N                  number of runs, 1 to 10000
#   --plant sim|rig    as ds_test.sh (rig: the DAQ emulator, always the wall clock)
#   --clock            the sim's clock (default: the scenario's, lockstep for the default)
#   --scenario FILE    default: config/ds_default.yaml
#
# Each run is classified from its exit status and exit_codes.txt: finished (exit 0, no node
# stopped), hung (a node had to be stopped after a deadline, or its teardown hung), failed
# (anything else; its reason is the first error line of the run). Prints the counts and the run
# directories of the runs that did not finish; writes them to runs/soak_<time>.txt too.
# Exit status: 0 if every run finished, 1 otherwise, 2 for bad arguments.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
usage() { sed -n '5,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
N=
PLANT=sim
CLOCK=
SCENARIO="$REPO/config/ds_default.yaml"
while [ $# -gt 0 ]; do
    case "$1" in
        --plant) PLANT="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --clock) CLOCK="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --scenario) SCENARIO="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        -h|--help) usage; exit 0 ;;
        -*) echo "soak.sh: error: unknown option '$1'" >&2; usage >&2; exit 2 ;;
        *) [ -z "$N" ] || { echo "soak.sh: error: one N only" >&2; exit 2; }; N="$1"; shift ;;
    esac
done
if ! [[ "$N" =~ ^[0-9]+$ ]] || [ "$N" -lt 1 ] || [ "$N" -gt 10000 ]; then
    echo "soak.sh: error: N '${N}' is refused: allowed an integer in [1, 10000]" >&2
    usage >&2
    exit 2
fi
case "$PLANT" in sim|rig) ;; *)
    echo "soak.sh: error: --plant '$PLANT' is refused: allowed 'sim' or 'rig'" >&2; exit 2 ;;
esac
case "$CLOCK" in ''|lockstep|wall) ;; *)
    echo "soak.sh: error: --clock '$CLOCK' is refused: allowed 'lockstep' or 'wall'" >&2; exit 2 ;;
esac
if [ "$PLANT" = rig ] && [ "$CLOCK" = lockstep ]; then
    echo "soak.sh: error: --clock lockstep is refused with --plant rig (the rig is the wall" \
         "clock)" >&2
    exit 2
fi
[ -f "$SCENARIO" ] || { echo "soak.sh: error: scenario '$SCENARIO' not found" >&2; exit 2; }

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
NAME="$(basename "$SCENARIO" .yaml)"
RUN_SCENARIO="$WORK/$NAME.yaml"
if [ -n "$CLOCK" ]; then
    python - "$SCENARIO" "$RUN_SCENARIO" "$CLOCK" <<'EOF'
import sys
import yaml
data = yaml.safe_load(open(sys.argv[1]))
data.setdefault('/**', {}).setdefault('ros__parameters', {})['clock'] = sys.argv[3]
yaml.safe_dump(data, open(sys.argv[2], 'w'), sort_keys=False)
EOF
else
    cp "$SCENARIO" "$RUN_SCENARIO"
fi
mkdir -p "$REPO/runs"
REPORT="$REPO/runs/soak_$(date +%Y%m%d_%H%M%S)_${NAME}_${PLANT}${CLOCK:+_$CLOCK}.txt"
declare -A COUNT=([finished]=0 [failed]=0 [hung]=0)
NOT_FINISHED=()
T0=$SECONDS
for i in $(seq "$N"); do
    log="$WORK/run.log"
    code=0
    bash "$REPO/scripts/ds_test.sh" --plant "$PLANT" "$RUN_SCENARIO" > "$log" 2>&1 || code=$?
    run_dir="$(sed -n 's/^ds_test.sh: scenario .* -> \(.*\) (ROS_DOMAIN_ID=.*$/\1/p' "$log")"
    cp "$log" "${run_dir:-$WORK}/ds_test.log" 2>/dev/null || true
    if [ -f "$run_dir/exit_codes.txt" ] && grep -q ' hung\|teardown hung' "$run_dir/exit_codes.txt"; then
        kind=hung
    elif [ "$code" = 0 ]; then
        kind=finished
    else
        kind=failed
    fi
    COUNT[$kind]=$(( COUNT[$kind] + 1 ))
    why=""
    if [ "$kind" != finished ]; then
        why="$(grep -m1 'error\|failed\|hung\|tripped\|bag problems' "$log" | cut -c1-200)"
        NOT_FINISHED+=("$kind (exit $code): $run_dir: $why")
    fi
    echo "soak.sh: run $i/$N: $kind (exit $code, $((SECONDS - T0)) s so far)${why:+: $why}"
done
{
    echo "soak: $N runs of $NAME, --plant $PLANT${CLOCK:+ --clock $CLOCK}, $(date -u +%F) on" \
         "$(nproc) cores, $((SECONDS - T0)) s"
    echo "finished ${COUNT[finished]} / failed ${COUNT[failed]} / hung ${COUNT[hung]}"
    for line in "${NOT_FINISHED[@]}"; do echo "  $line"; done
} | tee "$REPORT"
[ "${COUNT[finished]}" = "$N" ]
