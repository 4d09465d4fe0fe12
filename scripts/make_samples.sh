#!/bin/sh
# Regenerate the synthetic sample clouds in sample_clouds/ (bit-identical: the generator
# is deterministic for a given seed).
#
#   scripts/make_samples.sh [BUILD_DIR]      (default: build)
#
# Each scene comes clean and with the paper's 0.2 % noise (std dev 0.002 of the longest
# bounding-box side), 60000 points, seed 1; noise does not move the clean points, so the
# clean and noisy truths are identical. Files per sample NAME:
#   NAME.pcd             points (x y z normal_x normal_y normal_z curvature, binary)
#   NAME_truth.pcd       clean position, instance, template coordinates tu tv tw
#   NAME_truth.json      scene, options, bounding box, instances with latent parameters
set -eu
cd "$(dirname "$0")/.."
BUILD_DIR=${1:-build}
SYNTH="$BUILD_DIR/bin/pcl_subsym_synth"
if [ ! -x "$SYNTH" ]; then
  echo "error: $SYNTH not found: build first (cmake -S . -B $BUILD_DIR && make -C $BUILD_DIR -j2)" >&2
  exit 2
fi
OUT=sample_clouds
POINTS=60000
SEED=1
mkdir -p "$OUT"
for scene in facade keyboard; do
  "$SYNTH" --scene "$scene" --points "$POINTS" --seed "$SEED" \
    -o "$OUT/${scene}_clean.pcd" --truth "$OUT/${scene}_clean_truth"
  "$SYNTH" --scene "$scene" --points "$POINTS" --seed "$SEED" --noise 0.002 \
    -o "$OUT/${scene}_noise02.pcd" --truth "$OUT/${scene}_noise02_truth"
done
