#!/usr/bin/env bash
# Installs the Debian packages nyqvol needs (only those missing), then configures and builds
# into ${NYQVOL_BUILD_DIR:-build}. Safe to run again: it does only what is left to do.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(cmake ninja-build g++ pkg-config
  libopenvdb-dev libboost-iostreams-dev libtbb-dev
  libopenimageio-dev openimageio-tools libglm-dev catch2
  libcli11-dev nlohmann-json3-dev zlib1g-dev libkissfft-dev
  libnifti2-dev libteem-dev libgdcm-dev libxsimd-dev libblosc-dev libpng-dev libopenexr-dev python3-pydicom
  python3-dev pybind11-dev python3-numpy python3-pytest python3-matplotlib
  libopenmpi-dev openmpi-bin clang-format
  libcpp-httplib-dev chromium python3-websocket)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

build="${NYQVOL_BUILD_DIR:-build}"
# Sort-last rendering under mpirun where MPI is installed (it is, above; a machine without it
# builds everything else).
mpi=OFF
command -v mpicxx >/dev/null && mpi=ON
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DNYQVOL_MPI=$mpi ${NYQVOL_CMAKE_ARGS:-} >/dev/null
cmake --build "$build" -j "$(nproc)"
