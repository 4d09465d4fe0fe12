#!/usr/bin/env bash
# Install, build and run the whole test suite (this is what CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
(cd build && ctest --output-on-failure -j "${JOBS:-2}" --timeout 900)
# Every loader under libFuzzer (ASan + UBSan) for a short fixed time from the
# repository's seed corpus and a fixed seed, so a loader change that brings back a known
# crash fails here (scripts/fuzz.sh SECONDS runs them for longer).
FUZZ_FRESH=1 FUZZ_ARGS="-seed=1" bash scripts/fuzz.sh "${FUZZ_SECONDS:-10}"
