#!/usr/bin/env bash
# Installs what is missing, configures (Release) and builds into ./build with 2 jobs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "${JOBS:-2}"
