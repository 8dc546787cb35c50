#!/usr/bin/env bash
# Real `canomap prepare` runs, each bundle then checked by NumPy alone (check_bundle.py):
# a simplified real scan (armadillo.off), a textured COLLADA duck, a textured GLB.
set -euo pipefail
CANOMAP=$1
PYTHON=$2
CGAL_MESHES=$3
DIR=$4
HERE=$(cd "$(dirname "$0")" && pwd)
rm -rf "$DIR" && mkdir -p "$DIR"
M=/usr/share/assimp/models

"$CANOMAP" prepare "$CGAL_MESHES/armadillo.off" -o "$DIR/armadillo" --vertices 3000 --lbo 64 --diameter 0.3
"$CANOMAP" prepare "$M/Collada/duck.dae" -o "$DIR/duck" --lbo 32 --frame keep -q  # assimp applies COLLADA's <unit>: metres
"$CANOMAP" prepare "$M/glTF2/BoxTextured-glTF-Binary/BoxTextured.glb" -o "$DIR/box" --lbo 8 --no-symmetry -q
"$CANOMAP" info "$DIR/armadillo" --verify

"$PYTHON" "$HERE/check_bundle.py" "$DIR/armadillo" "$DIR/duck" "$DIR/box"

# What object.json says must hold for the files it describes.
"$PYTHON" - "$DIR" <<'PY'
import json, sys, os
d = sys.argv[1]
a = json.load(open(os.path.join(d, "armadillo/object.json")))
assert a["canonical"]["simplified"] and a["vertex_count"] <= 3000, a["vertex_count"]
assert abs(a["diameter_m"] - 0.3) < 0.003, a["diameter_m"]          # --diameter 0.3 (canonical is simplified)
assert a["render"]["vertices"] == 26002
assert a["frame"] == "pca"
size = a["bbox_m"]["size"]
assert size[0] >= size[1] >= size[2] * 0.8, size                      # largest principal axis = x
duck = json.load(open(os.path.join(d, "duck/object.json")))
assert duck["render"]["materials"][0]["texture"].startswith("render/texture_0"), duck["render"]["materials"]
assert os.path.exists(os.path.join(d, "duck", duck["render"]["materials"][0]["texture"]))
assert duck["cleanup"]["welded_vertices"] > 0                          # the duck's UV seams were welded
assert duck["vertex_count"] < duck["render"]["vertices"]
box = json.load(open(os.path.join(d, "box/object.json")))
assert not box["symmetry"]["enabled"] and not os.path.exists(os.path.join(d, "box/symmetry.npy"))
assert box["vertex_count"] == 8 and box["render"]["vertices"] == 24     # a cube: 24 render vertices, 8 corners
print("object.json checks ok")
PY
