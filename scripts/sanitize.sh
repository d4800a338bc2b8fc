#!/usr/bin/env bash
# Builds everything with AddressSanitizer + UndefinedBehaviorSanitizer in build-asan/ and runs the
# default test set (ctest -LE bench) under them.   scripts/sanitize.sh [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${NYQVOL_ASAN_BUILD:-build-asan}
jobs=${NYQVOL_JOBS:-2}
# -g1: line tables for the reports' stack traces, without the full debug information (which makes
# the compile about 20% longer and the objects twice the size).
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
  -DNYQVOL_SANITIZE=ON -DNYQVOL_PYTHON=OFF
cmake --build "$build" -j"$jobs"
# Leak checking stays off: OpenVDB and TBB keep process-lifetime singletons.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1:strict_string_checks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# A test that runs past 300 s (the longest takes about 60 s here) is stopped and run once more:
# GCC 12's AddressSanitizer allocator is not fork-safe, so a DICOM decode in its forked child
# (core/isolated_process) can, rarely, deadlock in malloc when another thread of the parent held
# the allocator's lock at fork; a real failure fails twice.
ctest --test-dir "$build" -LE bench --output-on-failure -j"$jobs" --timeout 300 --repeat until-pass:2 "$@"
