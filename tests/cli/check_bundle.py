"""Checks an object bundle with NumPy alone (none of our code): shapes, dtypes and the
mathematical properties each array must have. Usage: check_bundle.py BUNDLE [BUNDLE ...]"""
import hashlib
import json
import os
import sys

import numpy as np


def ply_counts(path):
    counts = {}
    with open(path, "rb") as f:
        for raw in f:
            line = raw.decode("ascii", "replace").strip()
            if line.startswith("element"):
                _, name, count = line.split()
                counts[name] = int(count)
            if line == "end_header":
                break
    return counts


def check(bundle):
    info = json.load(open(os.path.join(bundle, "object.json")))
    n, k = info["vertex_count"], info["lbo"]["k"]
    r = info["render"]["vertices"]

    for name, entry in info["files"].items():
        data = open(os.path.join(bundle, name), "rb").read()
        assert len(data) == entry["bytes"], name
        assert hashlib.sha256(data).hexdigest() == entry["sha256"], name

    assert ply_counts(os.path.join(bundle, "canonical.ply"))["vertex"] == n
    assert ply_counts(os.path.join(bundle, "render/mesh.ply"))["vertex"] == r

    basis = np.load(os.path.join(bundle, "lbo_basis.npy"))
    values = np.load(os.path.join(bundle, "lbo_eigenvalues.npy"))
    mass = np.load(os.path.join(bundle, "lbo_mass.npy"))
    assert basis.dtype == np.float32 and basis.shape == (n, k), (basis.dtype, basis.shape)
    assert values.dtype == np.float32 and values.shape == (k,)
    assert mass.dtype == np.float32 and mass.shape == (n,) and (mass > 0).all()
    assert np.all(np.diff(values) >= -1e-6 * abs(values).max()), "eigenvalues not ascending"
    assert abs(values[0]) < 1e-3 * values[1], "first eigenvalue is not ~0"
    gram = basis.T.astype(np.float64) @ (mass[:, None] * basis.astype(np.float64))
    assert np.abs(gram - np.eye(k)).max() < 1e-3, "basis is not M-orthonormal"
    assert abs(mass.sum() - info["area_m2"]) < 1e-3 * info["area_m2"]

    geo = np.load(os.path.join(bundle, "geodesics.npy"), mmap_mode="r")
    assert geo.dtype == np.float16 and geo.shape == (n, n), (geo.dtype, geo.shape)
    g = np.asarray(geo, dtype=np.float32)
    assert (np.diag(g) == 0).all()
    assert (g >= 0).all()
    assert (g == g.T).all(), "geodesics not symmetric"
    # A geodesic is never shorter than the straight line between its ends. The heat method has
    # errors of a few percent (more within a few edge lengths of the source, and on coarse
    # meshes: see the accuracy tests against CGAL), so this is a check for gross errors
    # (units, transposition): nearly all pairs at least the chord, none far below it.
    verts = read_ply_vertices(os.path.join(bundle, "canonical.ply"), n)
    mean_edge = np.sqrt(info["geodesics"]["heat_time_m2"])
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, n, 20000), rng.integers(0, n, 20000)
    chord = np.linalg.norm(verts[i] - verts[j], axis=1)
    far = np.isfinite(g[i, j]) & (chord > 3 * mean_edge)
    if far.sum() < 100:  # a tiny mesh (a cube) has few such pairs: use all non-adjacent ones
        far = np.isfinite(g[i, j]) & (chord > mean_edge)
    ratio = g[i, j][far] / chord[far]
    assert (ratio >= 0.99).mean() > 0.97, f"{(ratio < 0.99).mean():.1%} of pairs shorter than the chord"
    assert ratio.min() > 0.75, f"a geodesic {ratio.min():.2f} times the chord"
    assert np.nanmax(np.where(np.isfinite(g), g, np.nan)) < 2.5 * info["diameter_m"] * np.pi

    r2c = np.load(os.path.join(bundle, "render_to_canonical.npy"))
    assert r2c.dtype == np.int32 and r2c.shape == (r,)
    assert r2c.min() >= 0 and r2c.max() < n
    assert len(np.unique(r2c)) > 0.9 * n, "many canonical vertices are seen by no render vertex"

    png = open(os.path.join(bundle, "preview.png"), "rb").read()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR", "preview.png is not a PNG"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (960, 320), (width, height)

    if info["symmetry"]["enabled"]:
        sym = np.load(os.path.join(bundle, "symmetry.npy"))
        assert sym.dtype == np.int32 and sym.shape == (n,)
        assert (sym[sym] == np.arange(n)).all(), "symmetry is not an involution"
    print(f"ok {bundle}: N={n} K={k} R={r}, geodesics {g[np.isfinite(g)].max():.4f} m max, "
          f"eigenvalues {values[1]:.4g}..{values[-1]:.4g}")


def read_ply_vertices(path, n):
    with open(path, "rb") as f:
        header = []
        while True:
            line = f.readline().decode("ascii").strip()
            header.append(line)
            if line == "end_header":
                break
        props = [l.split()[-1] for l in header if l.startswith("property") and "list" not in l]
        # our writer: float x y z nx ny nz [s t] [uchar rgba] -- read the floats, skip the bytes
        fmt = []
        for l in header:
            if l.startswith("property") and "list" not in l:
                fmt.append(("f4" if l.split()[1] == "float" else "u1", l.split()[-1]))
            if l.startswith("element face"):
                break
        dtype = np.dtype([(name, "<" + t) for t, name in fmt])
        data = np.frombuffer(f.read(n * dtype.itemsize), dtype=dtype, count=n)
    return np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float64)


if __name__ == "__main__":
    for b in sys.argv[1:]:
        check(b)
