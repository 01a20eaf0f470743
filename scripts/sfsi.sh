#!/usr/bin/env bash
# Chapter 5 in simulation: run the SFSI scenarios through the ROS 2 node graph
# (scripts/ds_test.sh, one bag each), then compare them with ds-analyze into docs/sfsi/
# (creates .venv and installs everything first if needed). docs/sfsi.md shows the figures.
#
#   scripts/sfsi.sh [--out DIR]       default DIR: docs/sfsi
#
# Cases: the open-loop protocol of section 5.3.3 at 3 Hz, 0.1 g (rigid superstructure,
# superstructure 1 below 3 Hz, superstructure 2 above), the free-vibration series (Fig.
# 5.10b) and the closed-loop DS with a 1-DOF (El Centro) and a 2-DOF (harmonic) superstructure.
# Exit status: 0 if every test and analysis succeeded, 1 otherwise, 2 on bad arguments.
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/_setup.sh"
OUT="$REPO/docs/sfsi"
while [ $# -gt 0 ]; do
    case "$1" in
        --out) OUT="${2:-}"
               shift 2 || { echo "sfsi.sh: error: --out needs a directory" >&2; exit 2; } ;;
        -h|--help) sed -n '5,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "sfsi.sh: error: unknown argument '$1'" >&2; exit 2 ;;
    esac
done
[ -n "$OUT" ] || { echo "sfsi.sh: error: --out needs a directory" >&2; exit 2; }

declare -A RUN
for case in sfsi_rigid sfsi_superstructure1 sfsi_superstructure2 sfsi_free_vibration \
            sfsi_ds_1dof sfsi_ds_2dof; do
    log="$(mktemp)"
    if ! bash "$REPO/scripts/ds_test.sh" "$REPO/config/$case.yaml" > "$log" 2>&1; then
        cat "$log" >&2
        echo "sfsi.sh: $case failed" >&2
        exit 1
    fi
    RUN[$case]="$(sed -n 's/^ds_test.sh: scenario .* -> \(.*\) (ROS_DOMAIN_ID=.*$/\1/p' "$log")"
    rm -f "$log"
    echo "sfsi.sh: $case -> ${RUN[$case]}"
done

mkdir -p "$OUT"
ds-analyze "${RUN[sfsi_rigid]}" "${RUN[sfsi_superstructure1]}" "${RUN[sfsi_superstructure2]}" \
    --labels rigid "superstructure 1 (< 3 Hz)" "superstructure 2 (> 3 Hz)" \
    --no-frequencies --out "$OUT/open_loop"
ds-analyze "${RUN[sfsi_free_vibration]}" --labels "free-vibration series" --frequencies \
    --out "$OUT/free_vibration"
ds-analyze "${RUN[sfsi_rigid]}" "${RUN[sfsi_ds_2dof]}" \
    --labels "rigid (AMD held)" "DS: 2-DOF 2.5 Hz on the cap" --no-frequencies \
    --out "$OUT/closed_loop"
ds-analyze "${RUN[sfsi_ds_1dof]}" --labels "DS: 1-DOF 2.5 Hz, El Centro 0.2 g" \
    --no-frequencies --out "$OUT/ds_1dof"
for case in sfsi_ds_1dof sfsi_ds_2dof; do
    cp "${RUN[$case]}/summary.md" "$OUT/${case#sfsi_}_summary.md"
done
# the time histories' samples stay with the runs (ds-analyze RUN writes them again): in the
# docs the figures, the CSR and free-vibration tables
rm -f "$OUT"/*/sfsi_time_histories.csv
echo "sfsi.sh: figures and tables in $OUT"
