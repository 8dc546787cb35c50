#!/usr/bin/env bash
# `canomap parts add|list|remove|mirror|render` on a real bundle: results checked by NumPy
# (check_parts.py), the PNG decoded and its part colours counted; bad inputs each give one error
# line naming the flag or file, a non-zero exit, and leave parts.json as it was.
# usage: parts_cli.sh CANOMAP PYTHON SCRATCH
set -u
CANOMAP=$1 PYTHON=$2 DIR=$3
HERE=$(cd "$(dirname "$0")" && pwd)
rm -rf "$DIR" && mkdir -p "$DIR" && cd "$DIR" || exit 1
source "$HERE/../support/expect_error.sh"

"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o duck --diameter 0.12 --vertices 900 -q >/dev/null || exit 1
"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o nosym --name nosym --diameter 0.12 --vertices 600 --no-symmetry -q >/dev/null || exit 1

"$CANOMAP" parts add duck --name left_wing --seed 10 --seed 12 --radius 0.02 --color '#1f77b4' || fail "add"
"$CANOMAP" parts add duck --name beak --seed-point 0.06,0,0 --radius 0.003 || fail "add --seed-point"
"$CANOMAP" parts mirror duck --name left_wing || fail "mirror"
"$CANOMAP" parts add duck --name tmp --seed 5 --radius 0 || fail "add radius 0"
"$CANOMAP" parts remove duck --name tmp || fail "remove"
"$CANOMAP" parts list duck > list.txt || fail "list"
cat list.txt
grep -q "^left_wing " list.txt && grep -q "^right_wing " list.txt && grep -q "grasp point" list.txt && ! grep -q "^tmp " list.txt || fail "list content"
"$PYTHON" "$HERE/check_parts.py" duck duck/parts.json left_wing=right_wing || fail "NumPy check"
# --seed-point picks the vertex nearest to the point (NumPy over canonical.ply).
"$PYTHON" - <<'PY' || fail "seed-point"
import json, numpy as np
parts = {p["name"]: p for p in json.load(open("duck/parts.json"))["parts"]}
data = open("duck/canonical.ply", "rb").read()
head, body = data.split(b"end_header\n", 1)
lines = head.decode().splitlines()
n = int([l for l in lines if l.startswith("element vertex")][0].split()[-1])
vprops = []
inside = False
for l in lines:
    if l.startswith("element"): inside = l.startswith("element vertex")
    elif l.startswith("property") and inside: vprops.append(l.split()[1])
size = {"float": 4, "double": 8, "int": 4, "uchar": 1}
fmt = {"float": "f4", "double": "f8", "int": "i4", "uchar": "u1"}
v = np.frombuffer(body[: n * sum(size[t] for t in vprops)], dtype=np.dtype([(f"p{i}", "<" + fmt[t]) for i, t in enumerate(vprops)]))
xyz = np.stack([v["p0"], v["p1"], v["p2"]], 1).astype(np.float64)
nearest = int(np.argmin(((xyz - [0.06, 0, 0]) ** 2).sum(1)))
assert parts["beak"]["seed_vertices"] == [nearest], (parts["beak"]["seed_vertices"], nearest)
print(f"--seed-point 0.06,0,0 -> vertex {nearest}, as NumPy finds")
PY

"$CANOMAP" parts render duck -o parts.png || fail "render"
"$PYTHON" - <<'PY' || fail "render content"
import imageio, numpy as np
im = imageio.imread("parts.png").astype(int)
r, g, b = im[..., 0], im[..., 1], im[..., 2]
blue = ((b > r + 50) & (b > g + 10)).sum()       # left_wing, #1f77b4
orange = ((r > b + 80) & (g > b + 20) & (r > g)).sum()  # right_wing, tab10's second colour
print(f"parts.png {im.shape[1]}x{im.shape[0]}: {blue} blue (left_wing) and {orange} orange (right_wing) pixels")
assert im.shape[1] == 3 * 560 and blue > 200 and orange > 200
PY

# Bad inputs: one line on stderr naming the flag or file, exit != 0, parts.json untouched.
cp duck/parts.json before.json
expect_failure() {  # NAME NEEDLE ARGS...: canomap parts ARGS, and parts.json untouched
  local name=$1 needle=$2
  shift 2
  expect_error "$name" "$needle" "$CANOMAP" parts "$@" || return
  if ! cmp -s duck/parts.json before.json; then fail "$name: parts.json changed"; cp before.json duck/parts.json; fi
}
expect_failure seed_out_of_range "--seed" add duck --name x --seed 900 --radius 0.01
expect_failure seed_negative "--seed" add duck --name x --seed -1 --radius 0.01
expect_failure no_seed "--seed" add duck --name x --radius 0.01
expect_failure bad_name "--name" add duck --name "a/b" --seed 1 --radius 0.01
expect_failure bad_radius "--radius" add duck --name x --seed 1 --radius -2
expect_failure huge_radius "--radius" add duck --name x --seed 1 --radius 5
expect_failure bad_point "--seed-point" add duck --name x --seed-point 1,2 --radius 0.01
expect_failure bad_colour "--color" add duck --name x --seed 1 --radius 0.01 --color red
expect_failure exists "exists" add duck --name left_wing --seed 1 --radius 0.01
expect_failure remove_unknown "no part named" remove duck --name nope
expect_failure mirror_unknown "no part named" mirror duck --name nope
expect_failure mirror_exists "exists" mirror duck --name left_wing
expect_failure no_bundle "nothere" list nothere
"$CANOMAP" parts add nosym --name a --seed 1 --radius 0.01 >/dev/null
expect_failure no_symmetry "symmetry" mirror nosym --name a
expect_failure wrong_object "object" list nosym -o duck/parts.json
head -c 150 duck/parts.json > truncated.json
expect_failure truncated "truncated.json" list duck -o truncated.json
printf '{"version": 1, "object": "duck", "parts": [{"name": "a", "seed_vertices": [99999], "geodesic_radius_m": 0.01, "vertices": [1]}]}' > outofrange.json
expect_failure out_of_range_file "outofrange.json: parts[0].seed_vertices" list duck -o outofrange.json
expect_failure render_missing "missing.json" render duck missing.json -o never.png
test -e never.png && fail "render_missing: wrote never.png"

# --replace replaces; the previous file is kept as .bak.
"$CANOMAP" parts add duck --name left_wing --seed 1 --radius 0.01 --replace >/dev/null || fail "replace"
cmp -s duck/parts.json.bak before.json || fail "the .bak is not the previous parts.json"
"$PYTHON" "$HERE/check_parts.py" duck duck/parts.json >/dev/null || fail "NumPy check after replace"

if [ $failures -ne 0 ]; then echo "$failures failure(s)"; exit 1; fi
echo "parts_cli: OK"
