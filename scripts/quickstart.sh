#!/usr/bin/env bash
# Quick start: install, build, and run the main job on a bundled sample.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
sample=${1:-sample_clouds/facade_noise02.pcd}
out=${2:-out/quickstart}
echo "== pcl_subsym_detect $sample -o $out -v"
build/bin/pcl_subsym_detect "$sample" -o "$out" -v
echo "== outputs in $out:"
ls -l "$out"
