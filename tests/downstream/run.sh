#!/usr/bin/env bash
# ctest: install the built project into a scratch prefix, then configure, build and run
# a downstream project against it with find_package(pcl_subsym):
#  - main.cpp uses the parameters, the loader and the point types;
#  - compose.cpp composes the discrete detection from the classes by hand, and its groups
#    (complete instances, dimension) must be pcl_subsym_detect's on the same cloud (the
#    100k-point facade, random sampling, seed 1).
set -euo pipefail
build_dir=$1
src_dir=$2
work="$build_dir/downstream_test"
rm -rf "$work"
cmake --install "$build_dir" --prefix "$work/prefix" >/dev/null
cmake -S "$src_dir/tests/downstream" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/build" -j 2 >/dev/null
export LD_LIBRARY_PATH="$work/prefix/lib:${LD_LIBRARY_PATH:-}"
"$work/build/downstream"

"$build_dir/bin/pcl_subsym_synth" --scene facade --points 100000 --seed 1 -o "$work/facade.pcd" \
  --truth "$work/facade_truth" >/dev/null
"$build_dir/bin/pcl_subsym_detect" "$work/facade.pcd" -o "$work/detect" >/dev/null
"$work/build/compose" "$work/facade.pcd" > "$work/compose.txt"
python3 - "$work/detect/report.json" "$work/compose.txt" <<'PY'
import json, sys
report = json.load(open(sys.argv[1]))
tool = ["group %d: %d complete, dimension %d" % (i, sum(1 for x in g["instances"] if x["complete"]),
                                                 g["discrete_dimension"]) for i, g in enumerate(report["groups"])]
composed = [l.strip() for l in open(sys.argv[2]) if l.strip()]
print("pcl_subsym_detect:", tool)
print("composed by hand: ", composed)
if not tool:
    sys.exit("the facade gave no group: the comparison would prove nothing")
sys.exit(0 if tool == composed else "the classes composed by hand differ from pcl_subsym_detect")
PY
