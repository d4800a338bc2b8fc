#!/usr/bin/env bash
# The main job: set up, then render the CT tooth, shaded, with its shaded preset transfer function
# (data/tf/tooth_shaded.json: its "shading" material turns gradient shading on) into out/tooth.png
# with statistics in out/tooth.json.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
mkdir -p out
"${NYQVOL_BUILD_DIR:-build}"/apps/nyqvol render data/tooth_103x94x161_uint8.raw --tf tooth_shaded \
  --size 512x512 --step 0.5 --view 90,10 --up +z --out out/tooth.png --stats out/tooth.json "$@"
