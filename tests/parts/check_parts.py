"""Checks a parts.json against the bundle with NumPy alone (not our C++): every part's vertices are
exactly the canonical vertices whose smallest geodesic distance (geodesics.npy, float16 read as
float32) to a seed is <= geodesic_radius_m, plus the seeds; ids are in range; and, for pairs given
as LEFT=RIGHT, RIGHT's seeds are LEFT's mapped through symmetry.npy.

usage: check_parts.py BUNDLE PARTS_JSON [LEFT=RIGHT ...]
"""
import json
import sys

import numpy as np

bundle, parts_file = sys.argv[1], sys.argv[2]
info = json.load(open(f"{bundle}/object.json"))
geo = np.load(f"{bundle}/geodesics.npy", mmap_mode="r")
n = geo.shape[0]
assert geo.shape == (n, n) and geo.dtype == np.float16, (geo.shape, geo.dtype)
doc = json.load(open(parts_file))
assert doc["version"] == 1, doc["version"]
assert doc["object"] == info["name"], (doc["object"], info["name"])
by_name = {}
for p in doc["parts"]:
    seeds = np.asarray(p["seed_vertices"], dtype=np.int64)
    assert len(seeds) > 0 and seeds.min() >= 0 and seeds.max() < n, p["name"]
    d = geo[seeds].astype(np.float32).min(axis=0)
    expected = np.union1d(np.nonzero(d.astype(np.float64) <= p["geodesic_radius_m"])[0], seeds)
    got = np.asarray(p["vertices"], dtype=np.int64)
    assert np.all(np.diff(got) > 0), f"{p['name']}: vertices not ascending and unique"
    if not np.array_equal(got, expected):
        sys.exit(f"{p['name']}: {len(got)} vertices, NumPy's geodesic ball has {len(expected)}: "
                 f"{len(np.setdiff1d(got, expected))} extra, {len(np.setdiff1d(expected, got))} missing")
    by_name[p["name"]] = p
    print(f"{p['name']}: {len(got)} vertices = NumPy's geodesic ball (seeds {list(seeds)}, radius {p['geodesic_radius_m']} m)")
for pair in sys.argv[3:]:
    left, right = pair.split("=")
    sym = np.load(f"{bundle}/symmetry.npy")
    mapped = sym[np.asarray(by_name[left]["seed_vertices"])]
    assert list(mapped) == by_name[right]["seed_vertices"], (list(mapped), by_name[right]["seed_vertices"])
    assert by_name[right]["geodesic_radius_m"] == by_name[left]["geodesic_radius_m"]
    print(f"{right}: seeds = symmetry[{left}'s seeds]")
