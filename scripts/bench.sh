#!/usr/bin/env bash
# Builds every benchmark (Google Benchmark, benchmarks/<area>/) in build-bench/ and runs them, or
# only those named: scripts/bench.sh [bench_model bench_geometry ...]. Figures and the exact
# command lines of each area (thread counts, the fair-libtorch environment) are in
# benchmarks/README.md and benchmarks/<area>/README.md. Not part of the test command (CI time):
# run it after changing benchmarked code.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
build=${GMAP_BENCH_BUILD_DIR:-build-bench}
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DGMAP_BUILD_BENCHMARKS=ON \
  -DGMAP_BUILD_TESTS=OFF -DGMAP_BUILD_EXAMPLES=OFF -DGMAP_BUILD_APPS=OFF \
  -DGMAP_WITH_TORCH=${GMAP_WITH_TORCH:-ON}
targets=("$@")
if ((${#targets[@]} == 0)); then
  mapfile -t targets < <(cmake --build "$build" --target help | sed -n 's/^\.\.\. \(bench_[a-z_]*\).*/\1/p')
fi
cmake --build "$build" -j"${GMAP_JOBS:-2}" --target "${targets[@]}"
for t in "${targets[@]}"; do
  exe=$(find "$build/benchmarks" -type f -name "$t" -perm -u+x | head -1)
  echo "== $t"
  "$exe" --benchmark_min_time=0.2
done
