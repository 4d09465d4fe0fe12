#!/usr/bin/env bash
# Quick start: install, build, and run the main job on a bundled sample (60k points, so
# that each file stays under 2 MB: all 15 of its windows are found) and score it against
# the sample's truth; then on a 300k-point synthetic facade (all 15 windows), with two
# pictures: the instances, and a texture carried through the dense correspondences.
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
  echo "== score against the sample's ground truth (F1 at IoU >= 0.5, correspondence error)"
  build/bin/pcl_subsym_bench_score "$out/labels.pcd" sample_clouds/facade_clean_truth --report "$out/report.json" |
    grep -E '"(truth_instances|true_positives|predicted_instances|f1|median_correspondence_error)"'

  echo "== pcl_subsym_synth --scene facade --points 300000 -o out/facade300k.pcd --truth out/facade300k_truth"
  build/bin/pcl_subsym_synth --scene facade --points 300000 -o out/facade300k.pcd --truth out/facade300k_truth
  echo "== pcl_subsym_detect out/facade300k.pcd -o out/facade300k"
  build/bin/pcl_subsym_detect out/facade300k.pcd -o out/facade300k
  build/bin/pcl_subsym_render out/facade300k/labels.pcd --color-by label --view z -o out/facade300k/labels.png
  build/bin/pcl_subsym_render out/facade300k/labels.pcd --color-by texture --view z -o out/facade300k/texture.png
fi
