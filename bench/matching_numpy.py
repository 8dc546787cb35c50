"""NumPy on the matching bench's data: chunked nearest vertex (argmin) and top-K (argpartition,
then a sort of the K), as a user would write them. python3 matching_numpy.py DIR K"""
import sys
import time

import numpy as np

d, K = sys.argv[1], int(sys.argv[2])
q, v = np.load(f"{d}/queries.npy"), np.load(f"{d}/vertices.npy")
v2 = (v * v).sum(1)
chunk = 1000
t0 = time.perf_counter()
nearest = np.empty(len(q), np.int64)
for s in range(0, len(q), chunk):
    nearest[s:s + chunk] = np.argmin(v2[None, :] - 2 * q[s:s + chunk] @ v.T, axis=1)
t_argmin = time.perf_counter() - t0
t0 = time.perf_counter()
top = np.empty((len(q), K), np.int64)
for s in range(0, len(q), chunk):
    dist = v2[None, :] - 2 * q[s:s + chunk] @ v.T
    part = np.argpartition(dist, K - 1, axis=1)[:, :K]
    order = np.argsort(np.take_along_axis(dist, part, 1), axis=1)
    top[s:s + chunk] = np.take_along_axis(part, order, 1)
t_topk = time.perf_counter() - t0
ours = np.load(f"{d}/ours_index.npy")
agree = (ours[:, 0] == top[:, 0]).mean()
print(f"numpy_argmin_seconds {t_argmin:.4f}\nnumpy_topk_seconds {t_topk:.4f}\nnearest vertex equal to ours: {100 * agree:.2f}% of queries")
