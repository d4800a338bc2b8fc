#!/usr/bin/env bash
# Renders the shading/clipping pictures in docs/images/shaded/: for each bundled data set its
# gentle preset unshaded and with --shading on (same camera as scripts/docs-images.sh), plus the
# shaded presets tooth_shaded (whole and clipped to show the pulp) and headsq_shaded.
# Run after scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
nyqvol="${NYQVOL_BUILD_DIR:-build}/apps/nyqvol"
out=docs/images/shaded
mkdir -p "$out"
render() {  # name volume options...
  local name=$1 volume=$2; shift 2
  "$nyqvol" render "data/$volume" --size 384x384 --step 0.5 --background 0,0,0 -q \
    --out "$out/$name.png" "$@"
}
pair() {  # name volume camera options...
  local name=$1 volume=$2; shift 2
  render "${name}_unshaded" "$volume" --shading off "$@"
  render "${name}_shaded"   "$volume" --shading on  "$@"
}
pair tooth      tooth_103x94x161_uint8.raw   --view 90,10 --up +z
pair hipip      hipip_64x64x64_uint8.raw     --view 30,20
pair neghip     neghip_64x64x64_uint8.raw    --view 30,20
pair nucleon    nucleon_41x41x41_uint8.raw   --view 30,20
pair headsq     headsq.nhdr                  --view 150,15 --up -z
pair wdas_cloud wdas_cloud_sixteenth.vdb     --view 30,10
# The shaded presets (their "shading" material turns shading on; headlight).
render tooth_shaded_preset   tooth_103x94x161_uint8.raw --view 90,10 --up +z --tf tooth_shaded
# Cut along the tooth's long axis (it leans in y): keeps y + 0.34 z <= 81, the half away from
# the camera, so the pulp chamber and a root canal show on the cut face.
render tooth_clipped         tooth_103x94x161_uint8.raw --view 90,10 --up +z --tf tooth_shaded \
  --clip-plane 0,-1,-0.34,81
render headsq_shaded_preset  headsq.nhdr                --view 150,15 --up -z --tf headsq_shaded
