#!/usr/bin/env bash
# Run pcl_subsym_detect with default parameters on every real scan in ../shared/real/
# (see its SOURCES.md), score the NUIST facades against their authors' window and door
# labels (../shared/real/truth/, F1 at IoU >= 0.5 and >= 0.25 by pcl_subsym_bench_score),
# draw each result coloured by instance into docs/real_<scan>.png, save bench/real.json
# and print the README's table. The work is done by scripts/figures.py (its "real" part).
#   bash scripts/real_scans.sh [REAL_DIR] [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
exec python3 scripts/figures.py run --only real --real "${1:-../shared/real}" --out "${2:-out/figures}"
