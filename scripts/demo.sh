#!/usr/bin/env bash
# The whole pipeline on the bundled default object, at small scale. Until the later stages
# exist, this prepares the object bundle and prints what it made.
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
