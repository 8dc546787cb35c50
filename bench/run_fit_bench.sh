#!/usr/bin/env bash
# Issue 16's goal for `canomap fit` (docs/fit.md): on 2 cores, a 60-minute fit of a mesh it has
# never seen reaches a held-out median geodesic error <= 5% of the diameter and ADD-S recall >= 90%.
#   bash bench/run_fit_bench.sh BUILD OUT [SCAN [MINUTES [fit flags...]]]
# SCAN defaults to the default object (canomap turtle, with its parts); armadillo:
#   bash bench/run_fit_bench.sh build /tmp/fit-arm build/testdata/cgal/data/meshes/armadillo.off 60 --diameter 0.3
# Nothing else should run on the machine meanwhile: the budget is wall-clock time.
set -euo pipefail
BUILD=${1:-build} OUT=$2
SCAN=${3:-} MINUTES=${4:-60}
shift $(( $# < 4 ? $# : 4 ))
C=${CANOMAP:-$BUILD/cli/canomap}
mkdir -p "$OUT"
PARTS=()
if [ -z "$SCAN" ]; then
  "$C" turtle -o "$OUT/turtle" > /dev/null
  SCAN=$OUT/turtle/turtle.glb
  PARTS=(--parts "$OUT/turtle/parts.json")
fi
RESUME=()
[ -f "$OUT/fit/fit.json" ] && RESUME=(--resume)
/usr/bin/time -v "$C" fit "$SCAN" -o "$OUT/fit" --minutes "$MINUTES" "${PARTS[@]}" "$@" "${RESUME[@]}" 2> >(tee "$OUT/fit.log" >&2)
/usr/bin/python3 - "$OUT/fit/fit.json" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
s, st = d["summary"], d["stages"]
ge, adds = s["median_geodesic_error"], s["adds_rigid"]
print(f"frames {st['render']['frames']}, steps {st['train']['steps']}, {st['train']['images_per_s']:.1f} images/s")
print(f"held-out median geodesic error {ge:.3f} of the diameter (goal <= 0.050): {'met' if ge <= 0.05 else 'not met'}")
print(f"held-out ADD-S 0.1d rigid {100 * adds:.1f}% (goal >= 90%): {'met' if adds >= 0.9 else 'not met'}; deformed {100 * s['adds_deformed']:.1f}%")
EOF
