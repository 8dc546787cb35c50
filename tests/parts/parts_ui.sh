#!/usr/bin/env bash
# The parts page end to end in a real browser (Playwright + Debian's headless Chromium), then the
# saved parts.json checked against NumPy's geodesic ball and against `canomap parts add` for the
# same seed and radius (the CLI and the page must give the same vertex set).
# usage: parts_ui.sh CANOMAP PYTHON WEB_DIR CHROMIUM SCRATCH
set -euo pipefail
CANOMAP=$1 PYTHON=$2 WEB=$3 CHROMIUM=$4 SCRATCH=$5
HERE=$(cd "$(dirname "$0")" && pwd)
rm -rf "$SCRATCH" && mkdir -p "$SCRATCH"
cd "$SCRATCH"

"$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o duck --diameter 0.12 --vertices 1200 -q >/dev/null
node "$HERE/parts_ui_browser.js" "$CANOMAP" "$SCRATCH/duck" "$SCRATCH/parts.json" "$SCRATCH/parts-ui.png" "$WEB" "$CHROMIUM"
test -s parts-ui.png
test -s parts.json.bak  # the second save kept the first file
"$PYTHON" "$HERE/check_parts.py" duck parts.json left_wing=right_wing

# The CLI, from the seed and radius the page saved, gives the same vertices.
read -r SEED RADIUS < <("$PYTHON" -c "import json; p=json.load(open('parts.json'))['parts'][0]; print(p['seed_vertices'][0], repr(p['geodesic_radius_m']))")
"$CANOMAP" parts add duck -o cli.json --name left_wing --seed "$SEED" --radius "$RADIUS" >/dev/null
"$CANOMAP" parts mirror duck -o cli.json --name left_wing >/dev/null
"$PYTHON" - <<'PY'
import json
ui = {p["name"]: p for p in json.load(open("parts.json"))["parts"]}
cli = {p["name"]: p for p in json.load(open("cli.json"))["parts"]}
for name in ("left_wing", "right_wing"):
    assert ui[name]["seed_vertices"] == cli[name]["seed_vertices"], name
    assert ui[name]["vertices"] == cli[name]["vertices"], f"{name}: the page saved {len(ui[name]['vertices'])} vertices, the CLI {len(cli[name]['vertices'])}"
    print(f"{name}: page and CLI agree ({len(cli[name]['vertices'])} vertices)")
PY
"$CANOMAP" parts render duck parts.json -o parts-render.png >/dev/null
echo "parts_ui: OK (screenshot $SCRATCH/parts-ui.png)"
