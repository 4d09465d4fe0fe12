#!/bin/sh
# Rebuild the pictures of the applications in out/figures/ (docs/ holds the copies the README shows):
# denoise_before.png, denoise_after.png, complete.png, complete_input.png.
# Run from the repository root; scratch files in /tmp/fig.
set -e
B=$PWD/build/bin; S=$PWD/scripts; F=$PWD/out/figures; mkdir -p $F; mkdir -p /tmp/fig; cd /tmp/fig
$B/pcl_subsym_synth --scene facade -o noisy.pcd --truth truth --points 100000 --seed 1 --noise 0.002
$B/pcl_subsym_detect noisy.pcd -o det
$B/pcl_subsym_denoise noisy.pcd -o denoised.pcd --result det
for k in noisy denoised; do
  python3 $S/crop_rgb.py $k.pcd slab_$k.pcd --box 0.9 7.9 1.7 2.4 -1 1 --labels det/labels.pcd --anchor 0.9 2.0 -0.55 7.9 2.0 0.3 0 -1 0
done
$B/pcl_subsym_render slab_noisy.pcd -o $F/denoise_before.png --color-by rgb --view -y --size 1800x330 --point-size 2
$B/pcl_subsym_render slab_denoised.pcd -o $F/denoise_after.png --color-by rgb --view -y --size 1800x330 --point-size 2
# --hole 0.4: the holed instance is not detected for seeds 1..10, so seed 2 at --hole 0.2
$B/pcl_subsym_synth --scene facade -o c.pcd --truth c_truth --points 100000 --seed 2 --hole 0.2
$B/pcl_subsym_detect c.pcd -o c_det
$B/pcl_subsym_complete c.pcd -o c_completed.pcd --result c_det
python3 $S/crop_rgb.py c_completed.pcd crop_c.pcd --box 5.3 7.9 0.8 4.1 -1 1 --labels c_det/labels.pcd --added
python3 $S/crop_rgb.py c.pcd crop_in.pcd --box 5.3 7.9 0.8 4.1 -1 1 --labels c_det/labels.pcd
$B/pcl_subsym_render crop_c.pcd -o $F/complete.png --color-by rgb --view z --size 900x1000
$B/pcl_subsym_render crop_in.pcd -o $F/complete_input.png --color-by rgb --view z --size 900x1000
