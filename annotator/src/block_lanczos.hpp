// Thick-restarted block Krylov eigensolver for the lowest eigenpairs of L x = lambda M x
// (M diagonal), with shift-invert blocks through a sparse Cholesky and all dense work in
// BLAS-3 (see lbo.cpp for why).
#pragma once

#include <Eigen/Sparse>

namespace canomap::detail {

struct BlockKrylovOptions {
  int block_size = 16;  // 8-16 were fastest on a 25K mesh; 32 and 64 converge in many more restarts
  int max_restarts = 60;
  double tolerance = 1e-9;  // relative residual |L y - lambda M y|_{M^-1} / lambda_max
  double shift = -0.01;
};

struct BlockKrylovResult {
  Eigen::VectorXd eigenvalues;
  Eigen::MatrixXd eigenvectors;  // M-orthonormal columns
  int restarts = 0;
  double max_residual = 0;
};

// Throws canomap::Error when it does not converge.
BlockKrylovResult lowestEigenpairs(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, int k,
                                   const BlockKrylovOptions& options);

}  // namespace canomap::detail
