#!/usr/bin/env bash
# Regenerate the experiments of the dissertation's chapter 4 in simulation and write
# docs/reproduction.md with its figures (creates .venv and installs everything first if needed).
#
#   scripts/reproduce.sh [--families 1,2,...] [--workers N] [--out DIR]
#
# Exit status: 0 if every check holds, 1 if one fails (listed), 2 on bad arguments.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
exec "$VENV/bin/ds-reproduce" --out docs "$@"
