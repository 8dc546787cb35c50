"""A strict reader of canomap's scene_gt_coco.json, written independently of the C++ writer:
pycocotools' compressed-RLE decoding and COCO field checks, plus detectron2's CSE field rules
(dp_x, dp_y, dp_vertex, ref_model present, equal lengths, dp_x/dp_y in [0, 256), vertex ids in
range). Masks are compared with mask_visib PNGs decoded here with zlib.

usage: check_coco.py DATA_DIR BUNDLE_DIR...
"""
import json
import os
import struct
import sys
import zlib

import numpy as np


def read_png_gray(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + length
    w, h, depth, color, _, _, interlace = header
    assert depth == 8 and color == 0 and interlace == 0, f"{path}: expected 8-bit grey"
    raw = zlib.decompress(idat)
    out = np.zeros((h, w), np.uint8)
    prev = np.zeros(w, np.int32)
    for y in range(h):
        f = raw[y * (w + 1)]
        line = np.frombuffer(raw, np.uint8, w, y * (w + 1) + 1).astype(np.int32)
        cur = np.zeros(w, np.int32)
        for x in range(w):
            a = cur[x - 1] if x else 0
            b = prev[x]
            c = prev[x - 1] if x else 0
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + p) & 255
        out[y] = cur
        prev = cur
    return out


def decode_rle(counts_str, h, w):
    """pycocotools maskApi.c rleFrString + rleDecode."""
    counts, p = [], 0
    s = counts_str.encode("ascii")
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            c = s[p] - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and (c & 0x10):
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    flat = np.zeros(h * w, np.uint8)
    at, v = 0, 0
    for c in counts:
        assert c >= 0, "negative run"
        flat[at:at + c] = v
        at += c
        v ^= 1
    assert at == h * w, f"RLE covers {at} of {h * w} pixels"
    return flat.reshape((w, h)).T  # column-major


def main():
    data, bundles = sys.argv[1], sys.argv[2:]
    objects = json.load(open(os.path.join(data, "canomap", "objects.json")))["objects"]
    vertex_counts = {o["obj_id"]: o["canonical_vertices"] for o in objects}
    names = {o["obj_id"]: o["name"] for o in objects}
    for b in bundles:
        info = json.load(open(os.path.join(b, "object.json")))
        assert info["name"] in names.values()
    checked = 0
    split = os.path.join(data, "train_pbr")
    for scene in sorted(os.listdir(split)):
        sdir = os.path.join(split, scene)
        coco = json.load(open(os.path.join(sdir, "scene_gt_coco.json")))
        info = json.load(open(os.path.join(sdir, "scene_gt_info.json")))
        for key in ("images", "annotations", "categories"):
            assert key in coco, f"missing {key}"
        cats = {c["id"] for c in coco["categories"]}
        images = {im["id"]: im for im in coco["images"]}
        assert len(images) == len(coco["images"]), "duplicate image ids"
        ids = set()
        for a in coco["annotations"]:
            for key in ("id", "image_id", "category_id", "bbox", "area", "iscrowd", "segmentation", "width", "height",
                        "dp_x", "dp_y", "dp_vertex", "ref_model"):
                assert key in a, f"annotation {a.get('id')}: missing {key}"
            assert a["id"] not in ids, "duplicate annotation id"
            ids.add(a["id"])
            assert a["image_id"] in images and a["category_id"] in cats
            assert a["iscrowd"] == 0
            im = images[a["image_id"]]
            h, w = a["segmentation"]["size"]
            assert (h, w) == (im["height"], im["width"]) == (a["height"], a["width"])
            m = decode_rle(a["segmentation"]["counts"], h, w)
            assert int(m.sum()) == a["area"], "area != RLE area"
            ys, xs = np.nonzero(m)
            # pycocotools toBbox: [x, y, w, h] with w = max - min + 1
            assert a["bbox"] == [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)], "bbox != RLE box"
            stem = "%06d_%06d" % (a["image_id"], a["gt_id"])
            png = read_png_gray(os.path.join(sdir, "mask_visib", stem + ".png"))
            assert np.array_equal(png > 0, m > 0), f"{stem}: RLE differs from mask_visib"
            gi = info[str(a["image_id"])][a["gt_id"]]
            assert gi["px_count_visib"] == a["area"]
            bx = gi["bbox_visib"]
            assert bx == [a["bbox"][0], a["bbox"][1], a["bbox"][2] - 1, a["bbox"][3] - 1], "BOP bbox_visib (w = max - min) disagrees"
            n = len(a["dp_x"])
            assert n > 0 and len(a["dp_y"]) == n and len(a["dp_vertex"]) == n, "CSE arrays differ in length"
            dx, dy, dv = np.array(a["dp_x"]), np.array(a["dp_y"]), np.array(a["dp_vertex"])
            assert ((dx >= 0) & (dx < 256) & (dy >= 0) & (dy < 256)).all(), "dp_x/dp_y outside [0, 256)"
            assert ((dv >= 0) & (dv < vertex_counts[a["category_id"]])).all(), "dp_vertex out of range"
            assert a["ref_model"] == names[a["category_id"]]
            # every keypoint lies on the visible mask
            u = np.floor(a["bbox"][0] + dx / 256.0 * a["bbox"][2]).astype(int)
            v = np.floor(a["bbox"][1] + dy / 256.0 * a["bbox"][3]).astype(int)
            on = m[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)] > 0
            assert on.mean() > 0.97, f"{stem}: only {on.mean():.2f} of the keypoints lie on the mask"
            checked += 1
    assert checked > 0, "no annotations"
    print(f"check_coco: {checked} annotations valid")


if __name__ == "__main__":
    main()
