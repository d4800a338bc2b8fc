#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan + libFuzzer) in build-fuzz/ and runs each
# for a bounded time from its seed corpus (fuzz/corpus/<target>/). A crash reproducer is copied
# to tests/fuzz_regressions/<target>/ (the stress suite replays that folder) and the script fails.
#   scripts/fuzz.sh [SECONDS_PER_TARGET (default 20)] [TARGET ...]
# Needs clang-14 and libclang-rt-14-dev (Debian); installs them with apt-get when they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
seconds=${1:-20}
shift || true
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=(fuzz_raw fuzz_nrrd fuzz_nifti fuzz_tf_json fuzz_tf2d_json fuzz_camera_json fuzz_vdb fuzz_dicom fuzz_tiff fuzz_metaimage)
jobs=${NYQVOL_JOBS:-2}
build=${NYQVOL_FUZZ_BUILD:-build-fuzz}

# clang and its libFuzzer runtime (Debian), installed if missing, as scripts/setup.sh does.
missing=()
for p in clang-14 libclang-rt-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})) && command -v apt-get >/dev/null; then
  echo "fuzz.sh: installing ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
cc=$(command -v clang-14 || command -v clang) || { echo "fuzz.sh: clang not found (apt-get install -y clang-14 libclang-rt-14-dev)" >&2; exit 2; }
cxx=$(command -v clang++-14 || command -v clang++)
cmake -S . -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only -DNDEBUG" -DNYQVOL_FUZZ=ON -DNYQVOL_SANITIZE=ON \
  -DNYQVOL_BUILD_TESTS=OFF -DNYQVOL_BUILD_APPS=OFF -DNYQVOL_INSTALL=OFF -DNYQVOL_PYTHON=OFF >/dev/null
cmake --build "$build" --target "${targets[@]}" -j"$jobs"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export NYQVOL_DATA_DIR="$root/data"
status=0
for t in "${targets[@]}"; do
  work="$build/fuzz-run/$t"
  rm -rf "$work"
  mkdir -p "$work/corpus" "$work/artifacts"
  cp "fuzz/corpus/$t"/* "$work/corpus/"
  # Inputs found earlier are seeds too: they must stay fixed.
  # (Not the upstream OpenVDB ones, oom-* and ub-openvdb-*: they only stop or slow the fuzzer.)
  if [[ -d "tests/fuzz_regressions/$t" ]]; then
    for r in "tests/fuzz_regressions/$t"/*; do
      case "$(basename "$r")" in oom-* | ub-openvdb-*) ;; *) cp "$r" "$work/corpus/" ;; esac
    done
  fi
  log="$work/fuzz.log"
  echo "== $t: ${seconds} s"
  # Fork mode keeps fuzzing after a crash; every artifact is classified below.
  (cd "$work" && "$root/$build/fuzz/$t" -fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1 \
     -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=10 \
     -artifact_prefix=artifacts/ corpus) >"$log" 2>&1 || true
  execs=$(grep -oE "^#[0-9]+" "$log" | tail -1 | tr -d '#')
  echo "$t: ${execs:-?} executions, corpus $(ls "$work/corpus" | wc -l) inputs"
  oom=0
  upstream=0
  for a in "$work/artifacts"/*; do
    [[ -f "$a" ]] || continue
    replay="$a.log"
    (cd "$work" && ASAN_OPTIONS=detect_leaks=0 exec "$root/$build/fuzz/$t" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=60 "$(realpath "$root/$a")") \
      >"$replay" 2>&1 && continue  # does not reproduce
    mkdir -p "tests/fuzz_regressions/$t"
    # OpenVDB's reader allocates sizes read from the file (bloscFromStream, zipFromStream, ...). In
    # a normal build that is std::bad_alloc, which loadVolume reports as InputError; under ASan it
    # is a report. Kept as oom-* regressions (replayed in normal builds), not counted as findings.
    if grep -qE "allocation-size-too-big|out of memory|out-of-memory" "$replay" &&
       grep -E "^ +#[0-9]+ 0x" "$replay" | head -12 | grep -q "libopenvdb"; then
      oom=$((oom + 1))
      # Three are kept already; NYQVOL_FUZZ_KEEP_OOM=1 adds new ones (the stress suite replays them).
      if [[ ${NYQVOL_FUZZ_KEEP_OOM:-0} == 1 ]]; then
        cp "$a" "tests/fuzz_regressions/$t/oom-$(basename "$a" | sed 's/^[a-z]*-//')"
        echo "  kept as tests/fuzz_regressions/$t/oom-$(basename "$a" | sed 's/^[a-z]*-//')"
      fi
      continue
    fi
    # UBSan inside OpenVDB's own headers (its reader, on damaged files): upstream code that the
    # ignorelist does not cover yet. Reported and kept beside the run, not counted as ours.
    if grep -q "runtime error:" "$replay" && ! grep -q "ERROR: AddressSanitizer" "$replay" &&
       grep -E "^ +#0 0x" "$replay" | head -1 | grep -qE "/openvdb/|libopenvdb"; then
      upstream=$((upstream + 1))
      echo "  upstream: $(grep -m1 'runtime error:' "$replay" | sed 's/^.*include\///') ($a)"
      continue
    fi
    status=1
    cp "$a" "tests/fuzz_regressions/$t/"
    echo "$t: FOUND A CRASH, kept tests/fuzz_regressions/$t/$(basename "$a") (replay log: $replay)"
    grep -E "ERROR|SUMMARY|runtime error|#[0-9]+ 0x" "$replay" | head -20
  done
  ((oom == 0)) || echo "$t: $oom inputs make OpenVDB's reader allocate a size read from the file (upstream; std::bad_alloc -> InputError in a normal build; in $work/artifacts)"
done
exit $status
