"""The same 640x480 primary rays as raycast_bench, cast by Blender's mathutils BVHTree (run inside
Blender: blender -b -P raycast_others.py -- blender DIR) or by Open3D's RaycastingScene
(python3 raycast_others.py open3d DIR). Prints rays/s and the hit count."""
import json
import os
import sys
import time

import numpy as np


def load(dirname):
    cam = json.load(open(os.path.join(dirname, "camera.json")))
    data = open(os.path.join(dirname, "scene.ply"), "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().split("\n")
    nv = int([l for l in header if l.startswith("element vertex")][0].split()[2])
    nf = int([l for l in header if l.startswith("element face")][0].split()[2])
    v = np.frombuffer(data, "<f4", nv * 3, end).reshape(nv, 3)
    f = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<i4", 3)]), nf, end + nv * 12)["i"]
    T = np.array(cam["T_world_cam"]).reshape(4, 4)
    u, w = np.meshgrid(np.arange(cam["width"]), np.arange(cam["height"]))
    d = np.stack([(u - cam["cx"]) / cam["fx"], (w - cam["cy"]) / cam["fy"], np.ones_like(u, dtype=float)], -1).reshape(-1, 3)
    d = d @ T[:3, :3].T
    o = np.broadcast_to(T[:3, 3], d.shape)
    return v, f, o, d


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    which, dirname = argv[0], argv[1]
    v, f, o, d = load(dirname)
    if which == "blender":
        from mathutils import Vector
        from mathutils.bvhtree import BVHTree
        tree = BVHTree.FromPolygons(v.tolist(), f.tolist(), all_triangles=True)
        cam = json.load(open(os.path.join(dirname, "camera.json")))
        T = np.array(cam["T_world_cam"]).reshape(4, 4)
        origin = Vector(T[:3, 3].tolist())
        R = [Vector(T[:3, c].tolist()) for c in range(3)]
        # A Python annotator's per-pixel loop, as a Blender-based pipeline runs it: make the
        # pixel's ray, cast it.
        start = time.time()
        hits = 0
        for y in range(cam["height"]):
            for x in range(cam["width"]):
                ray = R[0] * ((x - cam["cx"]) / cam["fx"]) + R[1] * ((y - cam["cy"]) / cam["fy"]) + R[2]
                if tree.ray_cast(origin, ray)[0] is not None:
                    hits += 1
        t = time.time() - start
        # The cast alone, directions made beforehand (the most favourable way to measure Blender).
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        dirs = [Vector(x) for x in dn.tolist()]
        start = time.time()
        sum(1 for x in dirs if tree.ray_cast(origin, x)[0] is not None)
        t_cast = time.time() - start
        print(f"blender_cast_only_rays_per_s {len(d) / t_cast:.4g}  ({1e3 * t_cast:.1f} ms/frame)", flush=True)
    else:
        import open3d as o3d
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
        rays = o3d.core.Tensor(np.concatenate([o, d], 1).astype(np.float32))
        scene.cast_rays(rays)  # builds the BVH
        times = []
        for _ in range(9):
            start = time.time()
            ans = scene.cast_rays(rays, nthreads=0)
            times.append(time.time() - start)
        t = sorted(times)[len(times) // 2]
        hits = int(np.isfinite(ans["t_hit"].numpy()).sum())
    print(f"{which}_rays_per_s {len(d) / t:.4g}  ({1e3 * t:.1f} ms/frame, {hits} hits)", flush=True)


main()
