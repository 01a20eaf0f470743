#!/usr/bin/env bash
# Run the test suite (creates .venv and installs everything first if needed).
# Extra arguments go to pytest, e.g. scripts/test.sh -k design -x
# --fast (first): only the tests marked neither ros, process nor slow (setup.cfg), e.g.
# scripts/test.sh --fast -x; with no test left to run that is a pass, not pytest's exit 5.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
if [ "${1:-}" != --fast ]; then
    exec "$PY" -m pytest -q "$@"
fi
shift
status=0
"$PY" -m pytest -q -m 'not ros and not process and not slow' "$@" || status=$?
if [ "$status" -eq 5 ]; then
    echo "test.sh: --fast: no test without the ros, process and slow markers was selected" >&2
    exit 0
fi
exit "$status"
