// The first K eigenpairs of L phi = lambda M phi: the Laplace-Beltrami basis CSE uses as fixed
// vertex features. Shift-invert with a sparse Cholesky (CHOLMOD) of L - sigma M, in a thick-restarted
// block Krylov method whose dense work is BLAS-3 (default), or in Spectra's Lanczos.
#pragma once

#include <Eigen/Core>

#include "canomap/prepare/laplacian.hpp"

namespace canomap {

enum class EigenSolverKind {
  Auto,         // BlockKrylov (Spectra if it stagnates), or the dense solver for small meshes (K >= N/4 or N <= 600)
  BlockKrylov,  // ours: Krylov-Schur in blocks of 16 vectors, BLAS-3 orthogonalisation
  Spectra,      // Spectra's shift-invert Lanczos (one vector at a time)
  Dense     // Eigen's dense generalized solver: O(N^3), a reference for small meshes
};

struct LboOptions {
  int eigenpairs = 256;      // K; clamped to N - 1 for tiny meshes
  // Shift sigma of the shift-invert, as a multiple of 4 pi / area (scale invariant: on the unit
  // sphere this is sigma = -0.01). Negative, so that L - sigma M is positive definite.
  double relative_shift = -0.01;
  double tolerance = 1e-10;        // Spectra: relative Ritz tolerance
  double block_tolerance = 1e-9;   // BlockKrylov: |L phi - lambda M phi|_{M^-1} / lambda_K ...
  double block_attainable_ulps = 100;  // ... or this many ulps of lambda_max (what double arithmetic reaches)
  int max_iterations = 1000;
  int lanczos_vectors = 0;   // Spectra's ncv; 0: 2K + 1, capped at N
  int block_size = 16;       // BlockKrylov
  EigenSolverKind solver = EigenSolverKind::Auto;
};

struct LboBasis {
  Eigen::VectorXd eigenvalues;  // ascending, 1/m^2
  Eigen::MatrixXd basis;        // N x K, M-orthonormal columns; sign fixed: largest entry positive
  double shift = 0;             // the sigma used
  int iterations = 0;           // restarts (0 for the dense solver)
  std::string solver;           // "block-krylov", "spectra" or "dense"
  std::string fallback;         // why Auto left the block solver for Spectra; empty when it did not
  double fallback_after_s = 0;  // how long the block solver ran before it gave up
  double max_residual = 0;      // largest |L phi - lambda M phi|_{M^-1} / lambda_K over the K pairs
  double attainable_residual = 0;  // the same quantity's floor in double arithmetic on this mesh
};

// Throws canomap::Error when the solver does not converge (in Auto mode: when Spectra, after the
// block solver, does not either).
LboBasis computeLbo(const Laplacian& laplacian, const LboOptions& options = {});

}  // namespace canomap
