# Sourced by scripts/ds_test.sh and scripts/test.sh: creates the virtual environment at the
# repository root if it is missing, installs the requirements and the package, and keeps DDS
# discovery on this machine.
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
# Network rule: DDS discovery never leaves this machine; a domain of our own unless chosen.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}"
export MPLBACKEND=Agg
