// Thick-restarted block Krylov eigensolver for the lowest eigenpairs of L x = lambda M x
// (M diagonal), with shift-invert blocks through a sparse Cholesky and all dense work in
// BLAS-3 (see lbo.cpp for why).
#pragma once

#include <Eigen/Sparse>

#include "canomap/core/error.hpp"

namespace canomap::detail {

struct BlockKrylovOptions {
  int block_size = 16;  // 8-16 were fastest on a 25K mesh; 32 and 64 converge in many more restarts
  int max_restarts = 60;
  double tolerance = 1e-9;  // relative residual |L y - lambda M y|_{M^-1} / lambda_K (or attainableResidual)
  double shift = -0.01;
  // Explicit residual checks in a row that do not halve the best one so far, with the Krylov-Schur
  // estimates already converged, before the solve is declared stagnant (twice as many restarts
  // when the estimates themselves stop halving).
  int stagnant_checks = 3;
  double attainable_ulps = 100;  // the floor of attainableResidual, in units of eps * lambda_max's bound
};

struct BlockKrylovResult {
  Eigen::VectorXd eigenvalues;
  Eigen::MatrixXd eigenvectors;  // M-orthonormal columns
  int restarts = 0;
  double max_residual = 0;         // of the last explicit check, relative to lambda_K
  double attainable_residual = 0;  // attainableResidual, relative to lambda_K
};

// Thrown when the solve stops making progress or runs out of restarts: the caller may fall back.
class EigenSolveStalled : public Error {
 public:
  using Error::Error;
};

// The smallest residual |L y - lambda M y|_{M^-1} double arithmetic can be expected to reach:
// rounding errors of size eps in y's entries reach the high-frequency eigenvectors, which L
// multiplies by up to lambda_max. Meshes with a wide range of triangle sizes have lambda_max /
// lambda_K of 1e7 and more (libcgal-demo's camel: 7.7e6), where a residual of 1e-9 lambda_K is
// out of reach. lambda_max is bounded by Gershgorin's max_i sum_j |L_ij| / M_ii.
double attainableResidual(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, double ulps = 100);

// The Rayleigh quotients of the M-normalised columns of y (into lambda) and the largest residual
// |L y_j - lambda_j M y_j|_{M^-1}; workspace is resized to y's shape when it does not fit.
double explicitResiduals(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, const Eigen::Ref<const Eigen::MatrixXd>& y,
                         Eigen::MatrixXd& workspace, Eigen::VectorXd& lambda);

// Converged when every residual is below max(tolerance * lambda_K, attainableResidual).
// Throws EigenSolveStalled when it stagnates or exhausts its restarts.
BlockKrylovResult lowestEigenpairs(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, int k,
                                   const BlockKrylovOptions& options);

}  // namespace canomap::detail
