#!/usr/bin/env bash
# Regenerates docs/compare/: the nyqvol compare reports (table, Fig.-6-style plots, images and
# error images) for the tooth and hipip shown in the README and docs/sampling.md. Run after scripts/setup.sh; the
# benchmark suite (ctest -L bench -V) prints the same sweeps for every bundled data set.
set -euo pipefail
cd "$(dirname "$0")/.."
nyqvol="${NYQVOL_BUILD_DIR:-build}/apps/nyqvol"
mkdir -p docs/compare
"$nyqvol" compare data/tooth_103x94x161_uint8.raw --view 90,10 --up +z --size 96x96 --report docs/compare/tooth --overwrite "$@"
"$nyqvol" compare data/hipip_64x64x64_uint8.raw --view 30,20 --size 96x96 --report docs/compare/hipip --overwrite "$@"
