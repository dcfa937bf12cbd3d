#!/usr/bin/env bash
# The whole test suite: install dependencies, configure, build (2 jobs), run every test:
#  - the sanitized builds (build-asan/: ASan + UBSan in Debug with Eigen's asserts, the unit tests
#    of the core, backend, testing, geometry, io, loss, metrics, kinematics and scene areas and the
#    fuzz corpora; build-tsan/: TSan of the concurrency tests), see scripts/test_sanitizers.sh;
#  - the Release build (build/): the other areas' tests (nn, model, collision, pipeline, apps;
#    the concurrency tests run under TSan only), the tests of the sanitized areas that cannot run sanitized (malloc
#    counting, libtorch parity), the examples, tools, demos, the package test and clang-format.
#    Each unit test is built once, so CI stays within its 45 minutes on 2 cores; with
#    GMAP_SANITIZERS=OFF the Release build runs every test. The benchmarks are not built here
#    (about 4 minutes of both cores): scripts/bench.sh builds and runs them (GMAP_BENCHMARKS=ON
#    builds them here too).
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
skip=(-DGMAP_SKIP_SANITIZED_AREAS=OFF)
if [[ $sanitizers == ON ]]; then
  skip=(-DGMAP_SKIP_SANITIZED_AREAS=ON
        "-DGMAP_SANITIZED_AREAS=$(bash scripts/test_sanitizers.sh areas);concurrency")
fi
cmake -S . -B "$build" -G "Unix Makefiles" -DCMAKE_BUILD_TYPE=Release \
  -DGMAP_WITH_TORCH=${GMAP_WITH_TORCH:-ON} -DGMAP_BUILD_BENCHMARKS=${GMAP_BENCHMARKS:-OFF} \
  "${skip[@]}"
trees=$build
if [[ $sanitizers == ON ]]; then
  bash scripts/test_sanitizers.sh configure
  trees="$build ${GMAP_ASAN_BUILD_DIR:-build-asan} ${GMAP_TSAN_BUILD_DIR:-build-tsan}"
fi
make -j"$jobs" -f scripts/build_trees.mk TREES="$trees"
ctest --test-dir "$build" --output-on-failure -j"$jobs" --timeout 900
if [[ $sanitizers == ON ]]; then bash scripts/test_sanitizers.sh test; fi
