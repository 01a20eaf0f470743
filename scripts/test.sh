#!/usr/bin/env bash
# Run the test suite (creates .venv and installs everything first if needed).
# Extra arguments go to pytest, e.g. scripts/test.sh -k design -x
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
exec "$PY" -m pytest -q "$@"
