#!/usr/bin/env bash
# Quick start: install, build, and run the main job on a bundled sample; then on a
# 300k-point synthetic facade, the density at which the feature graph of every window
# is the same and detection finds all 15 windows (the bundled samples are 60k points so
# that each file stays under 2 MB; at that density the windows' graphs still differ).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
sample=${1:-sample_clouds/facade_clean.pcd}
out=${2:-out/quickstart}
echo "== pcl_subsym_detect $sample -o $out -v"
build/bin/pcl_subsym_detect "$sample" -o "$out" -v
echo "== outputs in $out:"
ls -l "$out"
if [ $# -eq 0 ]; then
  echo "== pcl_subsym_synth --scene facade --points 300000 -o out/facade300k.pcd --truth out/facade300k_truth"
  build/bin/pcl_subsym_synth --scene facade --points 300000 -o out/facade300k.pcd --truth out/facade300k_truth
  echo "== pcl_subsym_detect out/facade300k.pcd -o out/facade300k"
  build/bin/pcl_subsym_detect out/facade300k.pcd -o out/facade300k
  build/bin/pcl_subsym_render out/facade300k/labels.pcd --color-by label --view z -o out/facade300k/labels.png
fi
