"""`canomap prepare` with its defaults on a corpus of real meshes: every closed mesh of 2K-60K
vertices in libcgal-demo's data set, and every model of assimp-testmodels that loads. For each:
exit status, wall time, the canonical surface (pieces, wrap, one component, closed), the solver
and its residual, and whether every geodesic is finite (NumPy on geodesics.npy). With --scipy,
SciPy's eigsh on the same matrices (prepare_bench's eigensolve mode writes them) for the CGAL set,
with the eigenvalues compared to ours. Writes OUT/corpus.md (a table) and OUT/corpus.json.

usage: prepare_corpus.py BUILD OUT [--scipy] [--only SUBSTRING] [--timeout S]"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("build")
ap.add_argument("out")
ap.add_argument("--scipy", action="store_true")
ap.add_argument("--only", default="")
ap.add_argument("--timeout", type=int, default=1200)
ap.add_argument("--keep", action="store_true", help="keep the bundles (geodesics of 25K vertices are 1.25 GB each)")
args = ap.parse_args()
build, out = os.path.abspath(args.build), os.path.abspath(args.out)
os.makedirs(out, exist_ok=True)
canomap = f"{build}/cli/canomap"
cgal_dir = f"{build}/testdata/cgal/data/meshes"
assimp_dir = "/usr/share/assimp/models"
skip_ext = {".png", ".jpg", ".jpeg", ".bmp", ".tga", ".txt", ".mtl", ".bin", ".dds", ".gif", ".tif", ".pdf", ".md", ".html",
            ".xml", ".ini", ".exr", ".hdr", ".ktx", ".ktx2", ".skel", ".material", ".py", ".json", ".bvh", ".pk3", ".shader"}


def survey(files):
    rows = subprocess.run([f"{build}/bench/mesh_corpus", *files], capture_output=True, text=True, check=True).stdout.splitlines()
    head = rows[0].split("\t")
    return [dict(zip(head, r.split("\t"))) for r in rows[1:]]


cgal = [r for r in survey(sorted(f"{cgal_dir}/{f}" for f in os.listdir(cgal_dir)))
        if r["vertices"] and 2000 <= int(r["vertices"]) <= 60000 and int(r["boundary_edges"]) == 0]
assimp_files = sorted(os.path.join(d, f) for d, _, fs in os.walk(assimp_dir) for f in fs
                      if os.path.splitext(f)[1].lower() not in skip_ext)
assimp = [r for r in survey(assimp_files) if r["vertices"]]  # those that load
corpus = [("cgal", r) for r in cgal] + [("assimp", r) for r in assimp]
corpus = [(s, r) for s, r in corpus if args.only in r["file"]]
print(f"{len(cgal)} closed libcgal-demo meshes of 2K-60K vertices, {len(assimp)} assimp models that load "
      f"(of {len(assimp_files)} files)", flush=True)

results = []
for i, (source, r) in enumerate(corpus):
    path = r["file"]
    name = os.path.relpath(path, cgal_dir if source == "cgal" else assimp_dir)
    bundle = f"{out}/bundles/{source}/{name}".replace(" ", "_")
    os.makedirs(os.path.dirname(bundle), exist_ok=True)
    t = time.perf_counter()
    p = subprocess.run(["timeout", str(args.timeout), canomap, "prepare", path, "-o", bundle, "--diameter", "0.3", "-q", "-f"],
                       capture_output=True, text=True)
    row = {"source": source, "file": name, "input_vertices": int(r["vertices"]), "input_components": int(r["components"]),
           "rc": p.returncode, "wall_s": round(time.perf_counter() - t, 2)}
    if p.returncode != 0:
        lines = [l for l in p.stderr.splitlines() if l.strip()]
        row["error"] = lines[-1] if lines else f"exit {p.returncode}"
        row["error_lines"] = len(lines)
    else:
        info = json.load(open(f"{bundle}/object.json"))
        topo = info["canonical"]["topology"]
        g = np.load(f"{bundle}/geodesics.npy", mmap_mode="r")
        finite = all(np.isfinite(g[a:a + 2048]).all() for a in range(0, g.shape[0], 2048))
        row.update({"canonical_vertices": info["vertex_count"], "wrapped": info["canonical"].get("wrap") is not None,
                    "components": topo["components"], "boundary_edges": topo["boundary_edges"],
                    "solver": info["lbo"]["solver"], "fallback": "fallback" in info["lbo"],
                    "residual": info["lbo"].get("max_relative_residual"), "eigensolve_s": round(info["timings_s"]["eigensolve"], 2),
                    "geodesics_finite": bool(finite), "warnings": info.get("warnings", [])})
        if args.scipy and source == "cgal":
            d = f"{out}/matrices/{name}"
            b = subprocess.run([f"{build}/bench/prepare_bench", path, d, "256", "25000", "0", "eigensolve"], capture_output=True, text=True)
            s = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "eigsh_reference.py"), d], capture_output=True, text=True)
            for line in b.stdout.splitlines():
                if line.startswith("eigensolve_seconds"): row["bench_eigensolve_s"] = float(line.split()[1])
            for line in s.stdout.splitlines():
                if line.startswith("eigsh_seconds"): row["eigsh_s"] = float(line.split()[1])
                if "agree with ours to" in line: row["eigsh_agreement"] = float(line.split("to ")[1].split()[0])
            subprocess.run(["rm", "-rf", d])
        if not args.keep:
            subprocess.run(["rm", "-rf", bundle])
    results.append(row)
    ok = "ok" if row["rc"] == 0 and row.get("geodesics_finite") and row.get("components") == 1 else "FAIL" if row["rc"] == 0 else "error"
    print(f"[{i + 1}/{len(corpus)}] {source} {name}: {ok} {row['wall_s']} s "
          f"{row.get('error', '') or (str(row['canonical_vertices']) + ' vertices, ' + row['solver'] + (' (wrap)' if row['wrapped'] else ''))}",
          flush=True)
    json.dump(results, open(f"{out}/corpus.json", "w"), indent=1)

with open(f"{out}/corpus.md", "w") as f:
    f.write("| source | mesh | input vertices (pieces) | canonical vertices | wrap | solver | eigensolve s | SciPy eigsh s | eigenvalues vs eigsh | geodesics | total s |\n")
    f.write("|---|---|---|---|---|---|---|---|---|---|---|\n")
    for r in results:
        if r["rc"] != 0:
            f.write(f"| {r['source']} | {r['file']} | {r['input_vertices']} ({r['input_components']}) | error: {r['error'].replace('|', '/')} | | | | | | | {r['wall_s']} |\n")
            continue
        geo = "finite, 1 piece" if r["geodesics_finite"] and r["components"] == 1 else f"{r['components']} pieces"
        eigsh = f"{r['eigsh_s']:.2f}" if "eigsh_s" in r else ""
        agree = f"{r['eigsh_agreement']:.0e}" if "eigsh_agreement" in r else ""
        f.write(f"| {r['source']} | {r['file']} | {r['input_vertices']} ({r['input_components']}) | {r['canonical_vertices']} | "
                f"{'yes' if r['wrapped'] else ''} | {r['solver']}{' (fallback)' if r['fallback'] else ''} | {r['eigensolve_s']:.2f} | {eigsh} | "
                f"{agree} | {geo} | {r['wall_s']} |\n")
ok = sum(1 for r in results if r["rc"] == 0 and r["geodesics_finite"] and r["components"] == 1)
errors = [r for r in results if r["rc"] != 0]
print(f"{ok} of {len(results)} prepared into one connected surface with finite geodesics; {len(errors)} refused with an error")
