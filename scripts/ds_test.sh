#!/usr/bin/env bash
# The main job (creates .venv and installs everything first if needed).
# Until the node graph exists this designs the DS controller for the default testbed and VS
# (section 4.2.3: 1-DOF VS of 5 Hz, 5 %, m = M_t) and writes its report and Bode plots.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
cd "$REPO"
exec ds-design "$@"
