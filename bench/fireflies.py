"""Fireflies before/after (bench/run_fireflies_bench.sh): counts per megapixel and a crop grid.

usage: fireflies.py OUT_DIR GRID.png
"""
import glob, os, sys
import cv2
import numpy as np

root = sys.argv[1]
def frames(v):
    return sorted(glob.glob(f"{root}/{v}/train_pbr/000000/rgb/*.png"))

def fireflies(path):
    im = cv2.imread(path, cv2.IMREAD_COLOR).astype(np.float32) / 255
    lum = im @ np.array([0.0722, 0.7152, 0.2126], np.float32)  # BGR
    med = cv2.medianBlur((lum * 255).astype(np.uint8), 5).astype(np.float32) / 255
    return (lum - med) > 0.25, lum

stats = {}
for v in ("before", "clamped"):
    counts = []
    for f in frames(v):
        m, _ = fireflies(f)
        counts.append(m.sum() / m.size * 1e6)
    stats[v] = counts
    print(f"{v}: fireflies per megapixel: mean {np.mean(counts):.0f}, max {np.max(counts):.0f} over {len(counts)} frames")
diffs = []
for a, b in zip(frames("before"), frames("clamped")):
    ia = cv2.imread(a).astype(np.float32); ib = cv2.imread(b).astype(np.float32)
    diffs.append((ia.mean() - ib.mean()))
print(f"mean brightness lost to the clamp: {np.mean(diffs):.2f} of 255 levels")
print(f"ratio before / clamped: {np.mean(stats['before']) / max(1e-9, np.mean(stats['clamped'])):.1f}x fewer fireflies")

# Crop grid: the 3 frames with the most fireflies before, a 200x150 window around their densest part.
order = np.argsort(stats["before"])[::-1][:3]
rows = []
for i in order:
    m, _ = fireflies(frames("before")[i])
    dens = cv2.boxFilter(m.astype(np.float32), -1, (200, 150), normalize=False)
    y, x = np.unravel_index(np.argmax(dens), dens.shape)
    y0 = int(np.clip(y - 75, 0, m.shape[0] - 150)); x0 = int(np.clip(x - 100, 0, m.shape[1] - 200))
    cells = []
    for v in ("before", "clamped", "sensor"):
        im = cv2.imread(frames(v)[i])
        if v == "sensor":  # as the dataset stores it: JPEG quality 95
            ok, buf = cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, 95])
            im = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        crop = cv2.resize(im[y0:y0 + 150, x0:x0 + 200], (400, 300), interpolation=cv2.INTER_NEAREST)
        cells.append(cv2.copyMakeBorder(crop, 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=(255, 255, 255)))
    rows.append(np.hstack(cells))
grid = np.vstack(rows)
header = np.full((36, grid.shape[1], 3), 255, np.uint8)
for k, t in enumerate(["before: Blender defaults (clamp 10, caustics)", "clamp direct 2, indirect 1, no caustics", "+ colour-camera model, JPEG 95"]):
    cv2.putText(header, t, (8 + k * 404, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
cv2.imwrite(sys.argv[2], np.vstack([header, grid]))
print("wrote", sys.argv[2])
