#include "block_lanczos.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/Dense>
#include <algorithm>
#include <numeric>
#include <random>

#include "canomap/core/error.hpp"

extern "C" void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const double* alpha,
                       const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c,
                       const int* ldc);

namespace canomap::detail {

namespace {

using Matrix = Eigen::MatrixXd;

// C = alpha * op(A) * op(B) + beta * C through the system BLAS (OpenBLAS: multi-threaded).
// Eigen's own products are single-threaded here, and these are the solver's hot spots.
template <typename A, typename B, typename C>
void gemm(bool ta, bool tb, double alpha, const A& a, const B& b, double beta, C& c) {
  const int m = static_cast<int>(c.rows()), n = static_cast<int>(c.cols());
  const int k = static_cast<int>(ta ? a.rows() : a.cols());
  const int lda = static_cast<int>(a.outerStride()), ldb = static_cast<int>(b.outerStride()), ldc = static_cast<int>(c.outerStride());
  const char ca = ta ? 'T' : 'N', cb = tb ? 'T' : 'N';
  if (m == 0 || n == 0) return;
  dgemm_(&ca, &cb, &m, &n, &k, &alpha, a.data(), &lda, b.data(), &ldb, &beta, c.data(), &ldc);
}

// M-orthonormalises the columns of W in place (SVQB: eigen-decomposition of W^T M W, twice).
// Columns that are numerically dependent are replaced by random ones and the pass repeated.
void orthonormalizeBlock(Matrix& w, const Eigen::VectorXd& mass, std::mt19937& rng) {
  for (int pass = 0; pass < 3; ++pass) {
    const Matrix mw = mass.asDiagonal() * w;
    Matrix g(w.cols(), w.cols());
    gemm(true, false, 1.0, w, mw, 0.0, g);
    Eigen::SelfAdjointEigenSolver<Matrix> es(g);
    const Eigen::VectorXd d = es.eigenvalues();
    const double dmax = d.maxCoeff();
    bool deficient = false;
    Matrix scale = es.eigenvectors();
    for (Eigen::Index j = 0; j < d.size(); ++j) {
      if (d[j] <= 1e-14 * dmax) {
        deficient = true;
        scale.col(j).setZero();
      } else {
        scale.col(j) /= std::sqrt(d[j]);
      }
    }
    Matrix out(w.rows(), w.cols());
    gemm(false, false, 1.0, w, scale, 0.0, out);
    w = std::move(out);
    if (deficient) {
      std::normal_distribution<double> normal;
      for (Eigen::Index j = 0; j < d.size(); ++j)
        if (d[j] <= 1e-14 * dmax)
          for (Eigen::Index i = 0; i < w.rows(); ++i) w(i, j) = normal(rng);
      continue;
    }
    if (pass >= 1) return;
  }
}

// W -= V (V^T M W), twice (classical Gram-Schmidt: twice is enough), then M-orthonormal.
void orthogonalizeAgainst(const Eigen::Ref<const Matrix>& v, Matrix& w, const Eigen::VectorXd& mass, std::mt19937& rng) {
  for (int pass = 0; pass < 2; ++pass) {
    const Matrix mw = mass.asDiagonal() * w;
    Matrix h(v.cols(), w.cols());
    gemm(true, false, 1.0, v, mw, 0.0, h);
    gemm(false, false, -1.0, v, h, 1.0, w);
  }
  orthonormalizeBlock(w, mass, rng);
}

}  // namespace

BlockKrylovResult lowestEigenpairs(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, int k,
                                   const BlockKrylovOptions& options) {
  // Krylov-Schur with blocks on the shift-invert operator Op = (L - sigma M)^-1 M, self-adjoint
  // in the M inner product: its largest eigenvalues theta = 1 / (lambda - sigma) are the wanted
  // lowest lambda. Op's images of the basis (Z) are kept, so that the projected matrix
  // T = V^T M Op V is exact and a thick restart keeps the Krylov relation.
  const Eigen::Index n = L.rows();
  const int b = std::max(1, std::min(options.block_size, k));
  // Basis of about 2K vectors (ARPACK's and Spectra's default), K + b kept at a restart. Larger
  // bases or keeping more converged no faster on armadillo (25K vertices, K = 256).
  auto whole_blocks = [b](Eigen::Index x) { return (x + b - 1) / b * b; };
  const Eigen::Index keep = whole_blocks(k + b);
  const Eigen::Index m_max = whole_blocks(std::max<Eigen::Index>(2 * k, keep + 2 * b));
  if (m_max + b > n) throw Error("Laplace-Beltrami: mesh too small for the block solver");

  Eigen::SparseMatrix<double> shifted = L;
  for (Eigen::Index i = 0; i < n; ++i) shifted.coeffRef(i, i) -= options.shift * mass[i];
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> solver(shifted);
  if (solver.info() != Eigen::Success) throw Error("Laplace-Beltrami: L - sigma M is not positive definite (broken mesh?)");

  BlockKrylovResult result;
  std::mt19937 rng(12345);
  std::normal_distribution<double> normal;
  Matrix v(n, m_max + b), z(n, m_max);
  {
    Matrix start(n, b);
    for (Eigen::Index j = 0; j < b; ++j)
      for (Eigen::Index i = 0; i < n; ++i) start(i, j) = normal(rng);
    orthonormalizeBlock(start, mass, rng);
    v.leftCols(b) = start;
  }
  Eigen::Index nv = b;  // columns of V; Z holds Op of all but the last block
  const Eigen::VectorXd inv_mass = mass.cwiseInverse();

  for (result.restarts = 0; result.restarts <= options.max_restarts; ++result.restarts) {
    while (nv <= m_max) {  // Z gets Op of block nv - b; V gets block nv
      Matrix w = solver.solve(mass.asDiagonal() * v.middleCols(nv - b, b));
      z.middleCols(nv - b, b) = w;
      orthogonalizeAgainst(v.leftCols(nv), w, mass, rng);
      v.middleCols(nv, b) = w;
      nv += b;
    }
    const Eigen::Index m = nv - b;
    const auto basis = v.leftCols(m);
    const Matrix mz = mass.asDiagonal() * z.leftCols(m);
    Matrix t(m, m);
    gemm(true, false, 1.0, basis, mz, 0.0, t);
    t = 0.5 * (t + t.transpose()).eval();
    Eigen::SelfAdjointEigenSolver<Matrix> es(t);  // ascending theta: the wanted ones are last
    Matrix s(m, keep);
    for (Eigen::Index j = 0; j < keep; ++j) s.col(j) = es.eigenvectors().col(m - 1 - j);
    Matrix y(n, keep);
    gemm(false, false, 1.0, basis, s, 0.0, y);

    // Converged when the explicit residuals |L y - lambda M y|_{M^-1} of all k are small.
    const Matrix ly = L * y.leftCols(k);
    Eigen::VectorXd lambda(k);
    double worst = 0;
    for (int j = 0; j < k; ++j) {
      lambda[j] = y.col(j).dot(ly.col(j));  // Rayleigh quotient (y is M-normalised)
      const Eigen::VectorXd r = ly.col(j) - lambda[j] * mass.cwiseProduct(y.col(j));
      worst = std::max(worst, std::sqrt(r.cwiseAbs2().dot(inv_mass)));
    }
    worst /= std::max(std::abs(lambda.maxCoeff()), 1e-300);
    result.max_residual = worst;
    if (worst <= options.tolerance) {
      // Ritz values come in theta order; sort by lambda (ascending) to be safe.
      std::vector<int> order(k);
      std::iota(order.begin(), order.end(), 0);
      std::sort(order.begin(), order.end(), [&](int a, int c) { return lambda[a] < lambda[c]; });
      result.eigenvalues.resize(k);
      result.eigenvectors.resize(n, k);
      for (int j = 0; j < k; ++j) {
        result.eigenvalues[j] = lambda[order[j]];
        result.eigenvectors.col(j) = y.col(order[j]);
      }
      return result;
    }
    // Thick restart: the kept Ritz vectors, their images, then the last block (orthogonal to all).
    Matrix zy(n, keep);
    gemm(false, false, 1.0, z.leftCols(m), s, 0.0, zy);
    const Matrix tail = v.middleCols(m, b);
    v.leftCols(keep) = y;
    v.middleCols(keep, b) = tail;
    z.leftCols(keep) = zy;
    nv = keep + b;
  }
  throw Error("Laplace-Beltrami: the block eigensolver did not converge (residual " + std::to_string(result.max_residual) + ")");
}

}  // namespace canomap::detail
