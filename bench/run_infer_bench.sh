#!/usr/bin/env bash
# End-to-end inference time per frame and its breakdown (network, decode, matching, pose), from
# the timings_ms that canomap infer writes per image, over every frame of a split: the default
# method, then without ICP, then without the support plane, then the network through OpenCV DNN
# (the model's .onnx beside it); each variant's mean total as a ratio of the default's.
#   bash bench/run_infer_bench.sh BUILD MODEL.cmap SPLIT_DIR
set -euo pipefail
BUILD=${1:-build} MODEL=$2 SPLIT=$3
OUT=$BUILD/bench-infer
rm -rf "$OUT" && mkdir -p "$OUT"
summary() {
  /usr/bin/python3 - "$1" "$2" <<'PY'
import glob, json, statistics, sys
t = [json.load(open(f))["timings_ms"] for f in sorted(glob.glob(sys.argv[1] + "/*.json"))]
t = t[1:] if len(t) > 1 else t  # the first frame pays for lazy initialisation
keys = ["network", "decode", "matching", "pose", "total"]
total = statistics.mean(x["total"] for x in t)
base = glob.glob(sys.argv[1] + "/../default/*.json")
ratio = ""
if base and not sys.argv[1].endswith("/default"):
    b = [json.load(open(f))["timings_ms"] for f in sorted(base)]
    ratio = f"; {total / statistics.mean(x['total'] for x in (b[1:] if len(b) > 1 else b)):.2f}x the default's total"
print(f"{sys.argv[2]}: {len(t)} frames, mean ms: " + ", ".join(f"{k} {statistics.mean(x[k] for x in t):.1f}" for k in keys)
      + f"; median total {statistics.median(x['total'] for x in t):.1f}" + ratio)
PY
}
"$BUILD/cli/canomap" infer "$MODEL" "$SPLIT" -o "$OUT/default" --quiet > /dev/null
summary "$OUT/default" "default (RANSAC + ICP), libtorch"
"$BUILD/cli/canomap" infer "$MODEL" "$SPLIT" -o "$OUT/noicp" --no-icp --quiet > /dev/null
summary "$OUT/noicp" "RANSAC without ICP, libtorch"
"$BUILD/cli/canomap" infer "$MODEL" "$SPLIT" -o "$OUT/noplane" --no-support-plane --quiet > /dev/null
summary "$OUT/noplane" "default without the support plane, libtorch"
ONNX="${MODEL%.cmap}.onnx"
if [ -f "$ONNX" ]; then
  "$BUILD/cli/canomap" infer "$ONNX" "$SPLIT" -o "$OUT/onnx" --quiet > /dev/null
  summary "$OUT/onnx" "default, OpenCV DNN (ONNX)"
fi
