#!/usr/bin/env bash
# Set up, then run the test suite: everything but the benchmarks, then the benchmarks in their
# small configuration (hipip at 32x32) so that path runs on every change. Extra arguments go to
# the first ctest. The full benchmarks: ctest --test-dir build -L bench --output-on-failure -V
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
build="${NYQVOL_BUILD_DIR:-build}"
ctest --test-dir "$build" -LE bench --output-on-failure -j "$(nproc)" "$@"
NYQVOL_BENCH=small ctest --test-dir "$build" -L bench --output-on-failure
