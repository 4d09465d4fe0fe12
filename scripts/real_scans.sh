#!/usr/bin/env bash
# Run pcl_subsym_detect with default parameters on every real scan in ../shared/real/
# (see its SOURCES.md), score the NUIST facades against their authors' window labels
# (../shared/real/truth/, F1 at IoU >= 0.5 by pcl_subsym_bench_score), draw each result
# coloured by instance into docs/real_<scan>.png and print the README's table.
#   bash scripts/real_scans.sh [REAL_DIR] [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
real=${1:-../shared/real}
out=${2:-out/real}
bin=build/bin
mkdir -p "$out" docs
# The view that shows each scan's structure (a facade along its normal; Kinect frames
# along the camera axis).
declare -A view=([nuist_facade_area6]=y [nuist_street_1]=x [nuist_street_3]=x [Lille_street_small]=x
                 [lucy_vtkdata_50k]=y)
echo "| scan | points | time (s) | noise σ (file units) | resampled | groups | instances per group | dimensions | F1 vs truth |"
echo "|---|---|---|---|---|---|---|---|---|"
for f in "$real"/*.pcd "$real"/*.ply; do
  name=$(basename "${f%.*}")
  "$bin/pcl_subsym_detect" "$f" -o "$out/$name" -v > "$out/$name.log" 2>&1 || { echo "| $name | failed: see $out/$name.log |"; continue; }
  f1="—"
  if [ -f "$real/truth/${name}_truth.pcd" ]; then
    "$bin/pcl_subsym_bench_score" "$out/$name/labels.pcd" "$real/truth/${name}_truth" -o "$out/$name/score.json" > /dev/null
    f1=$(python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print('%.2f (%d of %d windows/doors, %d predicted)' % (s['f1'], s['true_positives'], s['truth_instances'], s['predicted_instances']))" "$out/$name/score.json")
  fi
  "$bin/pcl_subsym_render" "$out/$name/labels.pcd" --color-by label --view "${view[$name]:-z}" --size 640x480 \
    -o "docs/real_$name.png" > /dev/null
  python3 - "$out/$name/report.json" "$name" "$f1" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
g = r["groups"]
spacing = None
print("| %s | %d | %.1f | %.2g | %s | %d | %s | %s | %s |" % (
    sys.argv[2], r["num_points"], r["timings_s"]["total"], r["noise_estimate"],
    "yes" if r["resampled"] else "no", len(g),
    ", ".join(str(len(x["instances"])) for x in g) or "—",
    ", ".join(str(x["dimension"]) for x in g) or "—", sys.argv[3]))
PY
done
