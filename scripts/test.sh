#!/usr/bin/env bash
# Set up, then run the test suite (everything but the benchmarks; extra arguments go to ctest).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
ctest --test-dir "${NYQVOL_BUILD_DIR:-build}" -LE bench --output-on-failure -j "$(nproc)" "$@"
