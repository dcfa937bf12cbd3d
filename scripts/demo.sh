#!/usr/bin/env bash
# The main job: install dependencies, build the demo and run it on the shipped default model and
# sample. Extra arguments go to the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
GMAP_WITH_TORCH=OFF bash scripts/install_deps.sh
build=${GMAP_BUILD_DIR:-build-demo}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DGMAP_BUILD_TESTS=OFF \
  -DGMAP_BUILD_BENCHMARKS=OFF -DGMAP_WITH_TORCH=OFF
cmake --build "$build" -j"${GMAP_JOBS:-2}" --target gmap-tool
mkdir -p out
"$build/bin/gmap" demo "$@"
