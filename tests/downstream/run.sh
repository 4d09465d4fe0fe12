#!/usr/bin/env bash
# ctest: install the built project into a scratch prefix, then configure, build and run
# a downstream project against it with find_package(pcl_subsym).
set -euo pipefail
build_dir=$1
src_dir=$2
work="$build_dir/downstream_test"
rm -rf "$work"
cmake --install "$build_dir" --prefix "$work/prefix" >/dev/null
cmake -S "$src_dir/tests/downstream" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/build" -j 2 >/dev/null
LD_LIBRARY_PATH="$work/prefix/lib:${LD_LIBRARY_PATH:-}" "$work/build/downstream"
