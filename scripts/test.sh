#!/usr/bin/env bash
# The whole test suite: install dependencies, configure, build (2 jobs), run every test:
#  - the Release build (build/): every unit test, example, tool, demo, benchmark build, the fuzz
#    corpora, the package test and clang-format;
#  - the sanitized builds (build-asan/: ASan + UBSan in Debug with Eigen's asserts; build-tsan/:
#    TSan of the concurrency tests), see scripts/test_sanitizers.sh.
# The three trees are built under one make jobserver (scripts/build_trees.mk) so the 2 cores
# stay busy. GMAP_SANITIZERS=OFF leaves the sanitized builds out (refused under CI=true).
# Usage: scripts/test.sh            (build folders: build/, build-asan/, build-tsan/)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
build=${GMAP_BUILD_DIR:-build}
jobs=${GMAP_JOBS:-2}
sanitizers=${GMAP_SANITIZERS:-ON}
if [[ ${CI:-} == true && $sanitizers != ON ]]; then
  echo "scripts/test.sh: CI runs the sanitized builds; unset GMAP_SANITIZERS" >&2
  exit 2
fi
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
cmake -S . -B "$build" -G "Unix Makefiles" -DCMAKE_BUILD_TYPE=Release \
  -DGMAP_WITH_TORCH=${GMAP_WITH_TORCH:-ON}
trees=$build
if [[ $sanitizers == ON ]]; then
  bash scripts/test_sanitizers.sh configure
  trees="$build ${GMAP_ASAN_BUILD_DIR:-build-asan} ${GMAP_TSAN_BUILD_DIR:-build-tsan}"
fi
make -j"$jobs" -f scripts/build_trees.mk TREES="$trees"
ctest --test-dir "$build" --output-on-failure -j"$jobs" --timeout 900
if [[ $sanitizers == ON ]]; then bash scripts/test_sanitizers.sh test; fi
