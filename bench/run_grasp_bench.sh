#!/usr/bin/env bash
# Simulated M3/M4 (docs/robot.md): armadillo's parts defined from points of its canonical frame
# (the paper's belly, back, hands; head and feet), then `canomap eval --grasp` on a held-out
# dataset with each gripper profile: every strategy from the inferred and from the true poses.
#   bash bench/run_grasp_bench.sh BUILD MODEL.cmap BUNDLE DATA [FRAMES]
# BUNDLE: armadillo's bundle (canomap prepare BUILD/testdata/cgal/data/meshes/armadillo.off --diameter 0.3,
# default options, as the model was trained on); DATA: a dataset generated from it.
set -euo pipefail
BUILD=${1:-build} MODEL=$2 BUNDLE=$3 DATA=$4 FRAMES=${5:-100}
OUT=$BUILD/bench-grasp
rm -rf "$OUT" && mkdir -p "$OUT"
P=$OUT/parts.json
C="$BUILD/cli/canomap"
"$C" parts add "$BUNDLE" -o "$P" --name back --seed-point -0.03,0,0.08 --radius 0.04 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name belly --seed-point -0.03,0,-0.08 --radius 0.04 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name left_hand --seed-point -0.062,0.11,0.047 --radius 0.03 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name right_hand --seed-point -0.062,-0.11,0.047 --radius 0.03 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name head --seed-point -0.117,-0.027,0.02 --radius 0.03 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name left_foot --seed-point 0.148,0.035,0 --radius 0.03 >/dev/null
"$C" parts add "$BUNDLE" -o "$P" --name right_foot --seed-point 0.148,-0.035,0 --radius 0.03 >/dev/null
"$C" parts render "$BUNDLE" "$P" -o "$OUT/parts.png" >/dev/null
for g in soft-4finger robotiq-2f85; do
  "$C" eval "$MODEL" "$DATA" -o "$OUT/$g" --parts "$P" --default-only --max-images "$FRAMES" --grasp --grasp-gripper "$g" \
    --grasp-strategies mid,highest,best --quiet
  sed -n '/^## Grasps/,/^## Plots/p' "$OUT/$g/report.md" | grep '^|'
done
