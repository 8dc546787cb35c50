#!/usr/bin/env bash
# Issue #3's rendering benchmark: frames per minute with the default tabletop scene at 320x240 and
# 640x480, persistent Blender workers vs the naive way (a fresh Blender process for every frame,
# as many BlenderProc users run it: here --recycle 1, same frames, same seed), and the per-frame
# overhead outside Cycles' own render call. FRAMES frames per configuration (default 8).
set -euo pipefail
BUILD=${1:-build}
FRAMES=${2:-8}
OUT=$(realpath -m "$BUILD/bench-generate")
rm -rf "$OUT" && mkdir -p "$OUT"
CANOMAP=$(realpath "$BUILD/cli/canomap")
"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o "$OUT/duck" --diameter 0.12 -q > /dev/null
for res in 320x240 640x480; do
  for mode in persistent naive; do
    extra=()
    [ $mode = naive ] && extra=(--recycle 1)
    "$CANOMAP" generate "$OUT/duck" -o "$OUT/$res-$mode" -n "$FRAMES" --seed 1 --resolution $res -q "${extra[@]}" | tee "$OUT/$res-$mode.txt"
  done
  p=$(grep -o '[0-9.]* frames/min' "$OUT/$res-persistent.txt" | awk '{print $1}')
  n=$(grep -o '[0-9.]* frames/min' "$OUT/$res-naive.txt" | awk '{print $1}')
  awk -v p="$p" -v n="$n" -v r=$res 'BEGIN { printf "== %s: persistent %.2f frames/min, naive %.2f frames/min: %.2fx\n", r, p, n, p / n }'
done
