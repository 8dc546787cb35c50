"""SciPy's eigsh on the matrices prepare_bench wrote: the same generalized problem, the same shift
(shift-invert mode), the same K. Prints its time and how far its eigenvalues are from ours."""
import sys
import time

import numpy as np
import scipy.io
import scipy.sparse.linalg

d = sys.argv[1]
L = scipy.io.mmread(f"{d}/L.mtx").tocsc()
M = scipy.io.mmread(f"{d}/M.mtx").tocsc()
ours = np.load(f"{d}/eigenvalues.npy")
sigma = float(open(f"{d}/shift.txt").read())
k = len(ours)
t = time.perf_counter()
values, _ = scipy.sparse.linalg.eigsh(L, k=k, M=M, sigma=sigma, which="LM")
seconds = time.perf_counter() - t
values = np.sort(values)
rel = np.abs(values[1:] - ours[1:]) / values[1:]
print(f"scipy eigsh: {seconds:.2f} s; eigenvalues agree with ours to {rel.max():.1e} (max relative)")
print(f"eigsh_seconds {seconds:.3f}")
