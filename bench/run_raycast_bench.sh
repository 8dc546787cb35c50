#!/usr/bin/env bash
# Issue #4's ray-casting benchmark, all in one run on the same rays: our Embree packet caster vs
# single rtcIntersect1 rays, Blender's Python BVHTree.ray_cast, and Open3D's RaycastingScene
# (python3-open3d over the same Debian Embree, with bench/embree_mask_shim.c preloaded).
set -euo pipefail
BUILD=${1:-build}
MESH=${2:-$BUILD/testdata/cgal/data/meshes/armadillo.off}
OUT=$BUILD/bench-raycast
rm -rf "$OUT" && mkdir -p "$OUT"
HERE=$(cd "$(dirname "$0")" && pwd)
"$BUILD/bench/raycast_bench" "$MESH" "$OUT" | tee "$OUT/ours.txt"
blender -b --factory-startup -noaudio -P "$HERE/raycast_others.py" -- blender "$OUT" 2>/dev/null | grep rays_per_s | tee "$OUT/blender.txt"
LD_PRELOAD=$(realpath "$BUILD/bench/libembree_mask_shim.so") /usr/bin/python3 "$HERE/raycast_others.py" open3d "$OUT" | tee "$OUT/open3d.txt"
ours=$(awk '/^packets_[0-9]+threads/ {print $2; exit}' "$OUT/ours.txt")
blender=$(awk '/^blender_rays/ {print $2}' "$OUT/blender.txt")
blender_cast=$(awk '/^blender_cast_only/ {print $2}' "$OUT/blender.txt")
open3d=$(awk '{print $2}' "$OUT/open3d.txt")
awk -v a="$ours" -v b="$blender" -v bc="$blender_cast" -v c="$open3d" 'BEGIN {
  printf "ours %.3g rays/s: %.0fx Blender BVHTree.ray_cast per-pixel loop (%.0fx its cast alone), %.2fx Open3D RaycastingScene (goals: 40 M rays/s, > 80x, >= 1.0x)\n", a, a / b, a / bc, a / c }'
