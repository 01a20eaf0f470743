#!/usr/bin/env bash
# Benchmarks (not tests): real-time factor of the three runners and the wall-clock loop
# latency; writes docs/benchmarks.md. Run it on an otherwise idle machine.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
exec "$PY" -m ds_testbed.benchmark "$@"
