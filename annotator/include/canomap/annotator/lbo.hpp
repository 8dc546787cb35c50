// The first K eigenpairs of L phi = lambda M phi: the Laplace-Beltrami basis CSE uses as fixed
// vertex features. Shift-invert Lanczos (Spectra) with a sparse Cholesky (CHOLMOD) of L - sigma M.
#pragma once

#include <Eigen/Core>

#include "canomap/annotator/laplacian.hpp"

namespace canomap {

enum class EigenSolverKind {
  Auto,     // Spectra, or the dense solver for meshes too small for Lanczos (K >= N/2 or N <= 600)
  Spectra,  // sparse shift-invert Lanczos
  Dense     // Eigen's dense generalized solver: O(N^3), a reference for small meshes
};

struct LboOptions {
  int eigenpairs = 256;      // K; clamped to N - 1 for tiny meshes
  // Shift sigma of the shift-invert, as a multiple of 4 pi / area (scale invariant: on the unit
  // sphere this is sigma = -0.01). Negative, so that L - sigma M is positive definite.
  double relative_shift = -0.01;
  double tolerance = 1e-10;  // Spectra's relative convergence tolerance
  int max_iterations = 1000;
  EigenSolverKind solver = EigenSolverKind::Auto;
};

struct LboBasis {
  Eigen::VectorXd eigenvalues;  // ascending, 1/m^2
  Eigen::MatrixXd basis;        // N x K, M-orthonormal columns; sign fixed: largest entry positive
  double shift = 0;             // the sigma used
  int iterations = 0;           // Lanczos restarts (0 for the dense solver)
  std::string solver;           // "spectra" or "dense"
};

// Throws canomap::Error when the solver does not converge.
LboBasis computeLbo(const Laplacian& laplacian, const LboOptions& options = {});

}  // namespace canomap
