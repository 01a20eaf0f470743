# Sourced by the scripts: creates the virtual environment at the repository root if it is
# missing, installs the requirements and the package, and keeps DDS discovery on this machine.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO/.venv"
PY="$VENV/bin/python"
if [ ! -x "$PY" ]; then
    echo "ds_testbed: creating the virtual environment $VENV" >&2
    python3 -m venv "$VENV"
fi
STAMP="$VENV/.ds_testbed_installed"
WANT="$(cat "$REPO/requirements.txt" "$REPO/setup.py" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ]; then
    echo "ds_testbed: installing requirements and the package into $VENV" >&2
    "$PY" -m pip install --quiet --disable-pip-version-check -r "$REPO/requirements.txt"
    "$PY" -m pip install --quiet --disable-pip-version-check --no-deps -e "$REPO"
    echo "$WANT" > "$STAMP"
fi
export PATH="$VENV/bin:$PATH"
# Network rule: DDS discovery never leaves this machine; a domain of our own unless chosen:
# the first free one of 1-100, held by a lock file for as long as this script and the nodes it
# starts (they inherit the descriptor) run, so that concurrent runs never share a domain
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    for domain in $(seq 1 100 | shuf); do
        exec {DS_DOMAIN_LOCK}>"${TMPDIR:-/tmp}/ds_testbed_domain_$domain.lock"
        if flock -n "$DS_DOMAIN_LOCK"; then
            export ROS_DOMAIN_ID=$domain
            break
        fi
        exec {DS_DOMAIN_LOCK}>&-
    done
    if [ -z "${ROS_DOMAIN_ID:-}" ]; then
        echo "ds_testbed: error: no free ROS domain in 1-100 (every" \
             "${TMPDIR:-/tmp}/ds_testbed_domain_*.lock is held): set ROS_DOMAIN_ID" >&2
        exit 1
    fi
fi
export MPLBACKEND=Agg

# new_run_dir NAME: a new runs/<timestamp>_NAME directory of its own, also for two runs started
# in the same second (mkdir is atomic), into RUN_DIR
new_run_dir() {
    mkdir -p "$REPO/runs"
    RUN_DIR="$REPO/runs/$(date +%Y%m%d_%H%M%S)_$1"
    local i
    for i in $(seq 2 1000); do
        mkdir "$RUN_DIR" 2>/dev/null && return 0
        RUN_DIR="${RUN_DIR%_$((i - 1))}_$i"
    done
    echo "ds_testbed: error: no new run directory for $1 under $REPO/runs" >&2
    return 1
}

# run_deadline MODEL CLOCK DURATION POST: the seconds a whole run may take, 180 s of start-up +
# the test's DURATION [s] over the slowest real-time factor expected through the graph on a
# loaded 2-core machine (measured: docs/benchmarks.md; wall clock 1, AMD plants in lockstep ~1
# (0.25 here), laminar box 0.22) + POST s after its end
run_deadline() {
    local rtf
    case "$2:$1" in
        wall:*) rtf=1.0 ;; *:laminar_box) rtf=0.05 ;; *) rtf=0.25 ;;
    esac
    python3 -c "print(int(180 + $3 / $rtf + $4))"
}
