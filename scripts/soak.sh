#!/usr/bin/env bash
# Soak: run the default scenario N times in a row through scripts/ds_test.sh and count how the
# runs ended (creates .venv and installs everything first if needed).
#
#   scripts/soak.sh N [--plant sim|rig] [--clock lockstep|wall] [--scenario FILE]
#                     [--set NODE:PARAM=VALUE ...]
#
#   N                  number of runs, 1 to 10000
#   --plant sim|rig    as ds_test.sh (rig: the DAQ emulator, always the wall clock)
#   --clock            the sim's clock (default: the scenario's, lockstep for the default)
#   --scenario FILE    default: config/ds_default.yaml
#   --set              a parameter of one node set in the scenario (repeatable), e.g.
#                      hardware_bridge:controller_location=target
#
# Each run is classified from its exit status and exit_codes.txt: finished (exit 0, no node
# stopped), hung (a node had to be stopped after a deadline, or its teardown hung), failed
# (anything else; its reason is the first error line of the run). Prints the counts and the run
# directories of the runs that did not finish; writes them to runs/soak_<time>.txt too.
# Exit status: 0 if every run finished, 1 otherwise, 2 for bad arguments.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
usage() { sed -n '5,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
N=
PLANT=sim
CLOCK=
SCENARIO="$REPO/config/ds_default.yaml"
SETS=()
while [ $# -gt 0 ]; do
    case "$1" in
        --plant) PLANT="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --clock) CLOCK="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --scenario) SCENARIO="${2:-}"; shift 2 || { usage >&2; exit 2; } ;;
        --set) SETS+=("${2:-}"); shift 2 || { usage >&2; exit 2; } ;;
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
for item in "${SETS[@]}"; do
    if ! [[ "$item" =~ ^[a-z_]+:[a-z_.]+=.+$ ]]; then
        echo "soak.sh: error: --set '$item' is refused: allowed NODE:PARAM=VALUE" >&2
        exit 2
    fi
done

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
NAME="$(basename "$SCENARIO" .yaml)"
RUN_SCENARIO="$WORK/$NAME.yaml"
# the scenario with --clock (in /** and in every node section that sets its own: a node's own
# line beats /**) and each --set (in its node's section); a set value is read as YAML (3 -> 3,
# target -> 'target')
python - "$SCENARIO" "$RUN_SCENARIO" "$CLOCK" "${SETS[@]}" <<'EOF'
import sys
import yaml
data = yaml.safe_load(open(sys.argv[1]))
if sys.argv[3]:
    data.setdefault('/**', {}).setdefault('ros__parameters', {})['clock'] = sys.argv[3]
    for section in data.values():
        if 'clock' in ((section or {}).get('ros__parameters') or {}):
            section['ros__parameters']['clock'] = sys.argv[3]
for item in sys.argv[4:]:
    node, rest = item.split(':', 1)
    name, value = rest.split('=', 1)
    section = data.setdefault(node, {}).get('ros__parameters') or {}
    section[name] = yaml.safe_load(value)
    data[node]['ros__parameters'] = section
yaml.safe_dump(data, open(sys.argv[2], 'w'), sort_keys=False)
EOF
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
    # the rig's ticks without a fresh command, and the AMD force against the VS force
    held="$(sed -n 's/^daq_emulator: .*: \([0-9]*\) ticks, .*, \([0-9]*\) held .*/\2 of \1 held/p' "$log")"
    nrmse="$(sed -n 's/.*AMD force vs VS force from the measured w: NRMSE \([0-9.]* %\).*/force NRMSE \1/p' "$log")"
    # the sim's wall clock: plant_sim's ticks without a valve command
    [ -z "$held" ] && held="$(sed -n 's/^wall clock: frame -> valve command .*; missed ticks \([0-9]*\).*/\1 ticks missed/p' "$log")"
    if [ "$kind" != finished ]; then
        # the first error line, else the run's last line (a run that names nothing we look for
        # must not end the soak: grep finds nothing and pipefail fails the assignment)
        why="$(grep -m1 -i 'error\|failed\|hung\|tripped\|bag problems' "$log" || tail -n1 "$log")"
        why="${why:0:200}"
        NOT_FINISHED+=("$kind (exit $code): ${run_dir:-no run directory}: $why")
    fi
    echo "soak.sh: run $i/$N: $kind (exit $code, $((SECONDS - T0)) s so far)${held:+, $held}${nrmse:+, $nrmse}${why:+: $why}"
done
{
    echo "soak: $N runs of $NAME, --plant $PLANT${CLOCK:+ --clock $CLOCK}${SETS[*]:+ --set ${SETS[*]}}, $(date -u +%F) on" \
         "$(nproc) cores, $((SECONDS - T0)) s"
    echo "finished ${COUNT[finished]} / failed ${COUNT[failed]} / hung ${COUNT[hung]}"
    for line in "${NOT_FINISHED[@]}"; do echo "  $line"; done
} | tee "$REPORT"
[ "${COUNT[finished]}" = "$N" ]
