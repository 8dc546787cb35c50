#!/usr/bin/env bash
# Fireflies before/after (docs/generate.md, "Renders a camera could have taken"): the tabletop
# scene rendered three ways from the same seed (same scenes): Blender 3.4's defaults (clamp
# indirect 10, no direct clamp, caustics on), the shipped clamps, and the clamps with the
# colour-camera model. Prints isolated bright pixels per megapixel, the ratio, the brightness
# the clamp costs and Cycles' seconds per frame; writes the crop grid PNG.
# usage: run_fireflies_bench.sh [BUILD] [BUNDLE] [FRAMES] [GRID.png]
set -euo pipefail
BUILD=${1:-build}
FRAMES=${3:-8}
OUT=$(realpath -m "$BUILD/bench-fireflies")
GRID=$(realpath -m "${4:-$OUT/fireflies.png}")
CANOMAP=$(realpath "$BUILD/cli/canomap")
HERE=$(cd "$(dirname "$0")" && pwd)
rm -rf "$OUT" && mkdir -p "$OUT"
BUNDLE=${2:-}
if [ -z "$BUNDLE" ]; then
  BUNDLE=$OUT/duck
  "$CANOMAP" prepare /usr/share/assimp/models/Collada/duck.dae -o "$BUNDLE" --diameter 0.12 -q > /dev/null
fi
/usr/bin/python3 - "$HERE/../scenes/tabletop.json" "$OUT" <<'PY'
import json, sys
base = json.load(open(sys.argv[1]))
for name, render, sensor in [("before", {"clamp_direct": 0.0, "clamp_indirect": 10.0, "filter_glossy": 1.0, "caustics": True}, False),
                             ("clamped", {}, False), ("sensor", {}, True)]:
    s = json.loads(json.dumps(base))
    s["name"] = name
    s["render"].update(render)
    s["render"]["image_format"] = "png"  # lossless, to count pixels; the grid encodes JPEG 95 itself
    s["sensor_rgb"] = {"enabled": sensor}
    json.dump(s, open(f"{sys.argv[2]}/{name}.json", "w"), indent=1)
PY
for v in before clamped sensor; do
  "$CANOMAP" generate "$BUNDLE" --scene "$OUT/$v.json" -n "$FRAMES" --seed 21 --resolution 640x480 --workers 1 -o "$OUT/$v" -q > "$OUT/$v.log"
  echo "$v: $(grep -o 'per frame: [0-9.]* s in Cycles' "$OUT/$v.log")"
done
/usr/bin/python3 "$HERE/fireflies.py" "$OUT" "$GRID"
