#!/usr/bin/env bash
# The whole pipeline on the bundled default object, at small scale: the stages that exist so far.
set -euo pipefail
BUILD=${1:-build}
cd "$(dirname "$0")/.."
OUT=demo-output
SCAN=/usr/share/assimp/models/Collada/duck.dae   # textured COLLADA duck from assimp-testmodels
mkdir -p "$OUT"
echo "== canomap prepare $SCAN"
"$BUILD/cli/canomap" prepare "$SCAN" -o "$OUT/duck" --diameter 0.12 --force
echo
echo "== canomap info $OUT/duck --verify"
"$BUILD/cli/canomap" info "$OUT/duck" --verify
echo
echo "== canomap generate $OUT/duck -o $OUT/data -n 4 (tabletop, 320x240)"
rm -rf "$OUT/data"
"$BUILD/cli/canomap" generate "$OUT/duck" -o "$OUT/data" -n 4 --resolution 320x240 --seed 1
echo
echo "== canomap annotate $OUT/data --check"
"$BUILD/cli/canomap" annotate "$OUT/data" --check
echo
echo "images: $OUT/data/train_pbr/000000/rgb/, masks: mask_visib/, canonical vertices: canomap/vertex/"
