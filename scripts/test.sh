#!/usr/bin/env bash
# The whole test suite: install dependencies, configure, build (2 jobs), run every test.
# Usage: scripts/test.sh            (build folder: build/)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
build=${GMAP_BUILD_DIR:-build}
jobs=${GMAP_JOBS:-2}
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DGMAP_WITH_TORCH=${GMAP_WITH_TORCH:-ON}
cmake --build "$build" -j"$jobs"
ctest --test-dir "$build" --output-on-failure -j"$jobs" --timeout 900
