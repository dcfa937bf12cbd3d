#!/usr/bin/env bash
# The sanitized test builds (issue 19). Not yet called by .ci/run: measured cold on the 2-core VM
# (ccache off, 2026-12-22) the ASan build takes about 13 min and the TSan build about 5, so added
# to scripts/test.sh (~31 min cold) they would exceed CI's 45-minute budget.
#  1. ASan + UBSan, Debug (Eigen's bounds asserts on), -O1: the unit tests of the areas in
#     GMAP_ASAN_AREAS (default: core, backend, testing, geometry, io, loss, metrics, kinematics,
#     scene and the fuzz corpora: every parser and every geometric kernel. The nn, model,
#     pipeline, app and collision tests run in the Release suite: their sanitized debug builds
#     are too slow for CI's budget (one FCL collision test alone took over 9 minutes to compile
#     and assemble here); pass GMAP_ASAN_AREAS to add them); any report fails.
#  2. TSan, -O1: the concurrency tests (tests/concurrency, label "concurrency").
# Usage: scripts/test_sanitizers.sh   (build folders: build-asan/, build-tsan/)
set -euo pipefail
cd "$(dirname "$0")/.."
GMAP_WITH_TORCH=OFF bash scripts/install_deps.sh
jobs=${GMAP_JOBS:-2}
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
areas=${GMAP_ASAN_AREAS:-"core;backend;testing;geometry;io;loss;metrics;kinematics;scene;fuzz"}
common=(-DGMAP_WITH_TORCH=OFF -DGMAP_BUILD_BENCHMARKS=OFF -DGMAP_BUILD_EXAMPLES=OFF
        -DGMAP_BUILD_APPS=OFF)

asan=${GMAP_ASAN_BUILD_DIR:-build-asan}
cmake -S . -B "$asan" -DCMAKE_BUILD_TYPE=Debug "${common[@]}" "-DGMAP_TEST_AREAS=$areas" -DGMAP_SANITIZED=ON \
  "-DCMAKE_CXX_FLAGS=-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined" \
  "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined"
cmake --build "$asan" -j"$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir "$asan" --output-on-failure -j"$jobs" --timeout 1800

tsan=${GMAP_TSAN_BUILD_DIR:-build-tsan}
cmake -S . -B "$tsan" -DCMAKE_BUILD_TYPE=RelWithDebInfo "${common[@]}" -DGMAP_SANITIZED=ON \
  "-DGMAP_TEST_AREAS=concurrency" \
  "-DCMAKE_CXX_FLAGS=-O1 -g -fno-omit-frame-pointer -fsanitize=thread" \
  "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread"
cmake --build "$tsan" -j"$jobs"
TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
  ctest --test-dir "$tsan" --output-on-failure -j1 --timeout 1800 -L concurrency
