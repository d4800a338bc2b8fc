#!/usr/bin/env bash
# Renders a fixed set of scenes (every step policy, both integrators, both samplers, shaded,
# clipped, mapped, a 2D transfer function, a .vdb, jitter, sort-last under mpirun) with two builds
# and compares the images pixel for pixel (idiff, no tolerance) and the statistics but timings
# and measured memory: the check that a restructuring changed no render.
# Usage: scripts/render_check.sh OLD_BUILD NEW_BUILD   (build folders with apps/nyqvol)
set -uo pipefail
cd "$(dirname "$0")/.."
old="$1"; new="$2"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
T=data/tooth_103x94x161_uint8.raw
H=data/hipip_64x64x64_uint8.raw
tf() { echo "data/tf/$1.json"; }
scenes=(
  "uniform|$T --tf $(tf tooth) --view 90,10 --up +z"
  "adaptive|$T --tf $(tf tooth) --sampling adaptive"
  "adaptive_paper|$T --tf $(tf tooth) --sampling adaptive --adaptive-bound paper"
  "adaptive_paper_ref|$T --tf $(tf tooth) --sampling adaptive --adaptive-bound paper --precise"
  "global|$T --tf $(tf tooth) --sampling global"
  "kraus|$T --tf $(tf tooth) --sampling kraus"
  "preint|$T --tf $(tf tooth) --sampling preintegrated --step 1"
  "shaded|$T --tf $(tf tooth_shaded) --view 90,10 --up +z"
  "shaded_adaptive|$H --tf $(tf hipip) --shading on --sampling adaptive"
  "shaded_ref|$T --tf $(tf tooth_shaded) --precise --step 1"
  "clipped|$T --tf $(tf tooth_shaded) --clip-plane 0,-1,0,47"
  "clipbox|$T --tf $(tf tooth) --clip-box 10,10,10,80,80,120"
  "precise|$T --tf $(tf tooth) --precise"
  "openvdb|$T --tf $(tf tooth) --sampler openvdb --step 1"
  "jitter|$T --tf $(tf tooth) --jitter"
  "noskip|$T --tf $(tf tooth) --no-skip --simd off"
  "hipip|$H --tf $(tf hipip) --sampling global"
  "mapped|$T --tf $(tf tooth) --map always"
  "headsq|data/headsq.nhdr --tf $(tf headsq_shaded)"
  "tf2d|$T --tf $(tf tooth_2d) --sampling adaptive"
  "vdb|data/wdas_cloud_sixteenth.vdb --tf $(tf wdas_cloud)"
  "threads1|$T --tf $(tf tooth) --threads 1 --sampling adaptive"
)
render() {  # build, folder, name, arguments...
  local build=$1 dir=$2 name=$3; shift 3
  mkdir -p "$dir"
  "$build/apps/nyqvol" render "$@" --size 96x96 --out "$dir/$name.exr" --stats "$dir/$name.json" -q
}
bad=0
for s in "${scenes[@]}"; do
  name=${s%%|*}
  read -r -a args <<<"${s#*|}"
  render "$old" "$out/old" "$name" "${args[@]}" || { echo "$name: the old build failed"; bad=1; continue; }
  render "$new" "$out/new" "$name" "${args[@]}" || { echo "$name: the new build failed"; bad=1; continue; }
done
if command -v mpirun >/dev/null; then
  for side in old new; do
    build=$old; [ "$side" = new ] && build=$new
    mpirun --allow-run-as-root --oversubscribe -n 2 "$build/apps/nyqvol" render "$T" --tf "$(tf tooth)" \
      --size 96x96 --out "$out/$side/mpi.exr" --stats "$out/$side/mpi.json" -q || bad=1
  done
fi
same=0
for f in "$out"/old/*.exr; do
  b=$(basename "$f")
  if [ "$(idiff -fail 0 -failpercent 0 -warn 0 "$f" "$out/new/$b" 2>&1 | tail -1)" = PASS ]; then
    same=$((same + 1))
  else
    echo "$b: the images differ"; bad=1
  fi
done
python3 - "$out" <<'PY' || bad=1
import glob, json, os, sys
def strip(d):
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items()
                if k != "image" and not any(s in k for s in ("seconds", "per_second", "resident"))}
    return [strip(x) for x in d] if isinstance(d, list) else d
differ = [os.path.basename(f) for f in sorted(glob.glob(sys.argv[1] + "/old/*.json"))
          if strip(json.load(open(f))) != strip(json.load(open(f.replace("/old/", "/new/"))))]
for name in differ: print(name + ": the statistics differ")
sys.exit(1 if differ else 0)
PY
echo "render_check: $same images identical pixel for pixel"
exit "$bad"
