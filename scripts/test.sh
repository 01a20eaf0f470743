#!/usr/bin/env bash
# Run the test suite (creates .venv and installs everything first if needed).
# Extra arguments go to pytest, e.g. scripts/test.sh -k design -x (-n 0: in one process).
# Both lanes run over pytest-xdist workers (--dist loadgroup: the tests that share a run go to
# one worker, test/conftest.py). The full suite: DS_TEST_WORKERS workers (default five per two
# cores: its ROS and process tests spend much of their time waiting for the graphs and the
# processes they start; on this 2-core machine 4 workers left the CPU 45 % idle and took
# 479-511 s, 5 took 422 s, 6 saturated it in 440 s, 2026-12-22). --fast (first): only the
# tests marked neither ros, process nor slow (setup.cfg), one worker per core, e.g.
# scripts/test.sh --fast -x; with no test left to run that is a pass, not pytest's exit 5.
# Both end with the 20 slowest tests (pytest --durations), so CI's log shows where time goes.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
# numpy's BLAS on one thread: the suite's matrices are small, and two BLAS threads on this
# 2-core machine spin against each other and every process a test starts (the design tests
# took 3-5 times as long with two, 2026-12-22, under load; ds_test.sh does the same)
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
if [ "${1:-}" != --fast ]; then
    workers=${DS_TEST_WORKERS:-$(((5 * $(nproc) + 1) / 2))}
    exec "$PY" -m pytest -q --durations=20 -n "$workers" --dist loadgroup "$@"
fi
shift
status=0
"$PY" -m pytest -q --durations=20 -n auto --dist loadgroup \
    -m 'not ros and not process and not slow' "$@" || status=$?
if [ "$status" -eq 5 ]; then
    echo "test.sh: --fast: no test without the ros, process and slow markers was selected" >&2
    exit 0
fi
exit "$status"
