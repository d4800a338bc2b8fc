#!/usr/bin/env bash
# Renders the pictures in docs/images/ (one per bundled data set) with their statistics, as shown
# in the README. Run after scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
nyqvol="${NYQVOL_BUILD_DIR:-build}/apps/nyqvol"
mkdir -p docs/images
render() {  # name volume options...
  local name=$1 volume=$2; shift 2
  "$nyqvol" render "data/$volume" --size 512x512 --step 0.5 --background 0,0,0 \
    --out "docs/images/$name.png" --stats "docs/images/$name.json" "$@"
}
render tooth      tooth_103x94x161_uint8.raw   --view 90,10 --up +z
render hipip      hipip_64x64x64_uint8.raw     --view 30,20
render neghip     neghip_64x64x64_uint8.raw    --view 30,20
render nucleon    nucleon_41x41x41_uint8.raw   --view 30,20
render headsq     headsq.nhdr                  --view 150,15 --up -z
render wdas_cloud wdas_cloud_sixteenth.vdb     --view 30,10
