#!/usr/bin/env bash
# The sanitized test builds (issue 19), part of the README's test command (scripts/test.sh calls
# `configure` before its build and `test` after it, and builds these trees beside its own):
#  1. ASan + UBSan, Debug (Eigen's bounds asserts on), -O1: the unit tests of the areas in
#     GMAP_ASAN_AREAS (default: core, backend, testing, geometry, io, loss, metrics, kinematics,
#     scene and the fuzz corpora: every parser and every geometric kernel). The nn, model,
#     pipeline, app and collision tests run in the Release suite only: their sanitized builds
#     would take CI past its 45-minute budget (one FCL collision test alone took 9 minutes to
#     compile with full debug information); pass GMAP_ASAN_AREAS to add them. Any report fails.
#  2. TSan, -O1: the concurrency tests (tests/concurrency, label "concurrency").
# Compile-time choices, measured on tests/geometry/knn.cpp (2-core VM, 2026-12-22): -g1 (line
# tables, all a sanitizer report needs) instead of -g halves the time (52 s -> 29 s); UBSan's
# `vptr` and `null` checks cost another 8 s and are left out: gmap has no polymorphic class
# hierarchy for `vptr` to check, and a null dereference is a SEGV that ASan reports anyway.
# Every other UBSan check (alignment, bounds, shifts, overflow, float-cast-overflow, ...) is on.
# Usage: scripts/test_sanitizers.sh [configure|build|test|all|areas]   (default: all; `areas`
#        prints the ASan areas, for scripts/test.sh's Release tree to leave out)
#        build folders: build-asan/, build-tsan/ (GMAP_ASAN_BUILD_DIR, GMAP_TSAN_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
phase=${1:-all}
jobs=${GMAP_JOBS:-2}
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
asan=${GMAP_ASAN_BUILD_DIR:-build-asan}
tsan=${GMAP_TSAN_BUILD_DIR:-build-tsan}
areas=${GMAP_ASAN_AREAS:-"core;backend;testing;geometry;io;loss;metrics;kinematics;scene;fuzz"}
common=(-G "Unix Makefiles" -DGMAP_WITH_TORCH=OFF -DGMAP_BUILD_BENCHMARKS=OFF
        -DGMAP_BUILD_EXAMPLES=OFF -DGMAP_BUILD_APPS=OFF -DGMAP_SANITIZED=ON)
ubsan="-fsanitize=address,undefined -fno-sanitize=vptr,null -fno-sanitize-recover=undefined"
if [[ $phase == areas ]]; then echo "$areas"; exit 0; fi

if [[ $phase == configure || $phase == all ]]; then
  [[ $phase == all ]] && GMAP_WITH_TORCH=OFF bash scripts/install_deps.sh
  cmake -S . -B "$asan" -DCMAKE_BUILD_TYPE=Debug "${common[@]}" "-DGMAP_TEST_AREAS=$areas" \
    "-DCMAKE_CXX_FLAGS=-O1 -g1 -fno-omit-frame-pointer $ubsan" \
    "-DCMAKE_CXX_FLAGS_DEBUG=" "-DCMAKE_EXE_LINKER_FLAGS=$ubsan"
  cmake -S . -B "$tsan" -DCMAKE_BUILD_TYPE=Debug "${common[@]}" "-DGMAP_TEST_AREAS=concurrency" \
    "-DCMAKE_CXX_FLAGS=-O1 -g1 -fno-omit-frame-pointer -fsanitize=thread" \
    "-DCMAKE_CXX_FLAGS_DEBUG=" "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread"
fi
if [[ $phase == build || $phase == all ]]; then
  make -j"$jobs" -f scripts/build_trees.mk TREES="$asan $tsan"
fi
if [[ $phase == test || $phase == all ]]; then
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir "$asan" --output-on-failure -j"$jobs" --timeout 1800
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
    ctest --test-dir "$tsan" --output-on-failure -j1 --timeout 1800 -L concurrency
fi
