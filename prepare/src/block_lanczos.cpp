#include "block_lanczos.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/Dense>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "canomap/core/error.hpp"
#include "canomap/core/progress.hpp"
#include "canomap/core/threads.hpp"

extern "C" void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k, const double* alpha,
                       const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c,
                       const int* ldc);
extern "C" void dsyevr_(const char* jobz, const char* range, const char* uplo, const int* n, double* a, const int* lda, const double* vl,
                        const double* vu, const int* il, const int* iu, const double* abstol, int* m, double* w, double* z, const int* ldz,
                        int* isuppz, double* work, const int* lwork, int* iwork, const int* liwork, int* info);

namespace canomap::detail {

namespace {
using Matrix = Eigen::MatrixXd;

// Whether a quantity that should fall keeps falling: stalled after `patience` values in a row
// that do not halve the best one so far.
class HalvingWatch {
 public:
  explicit HalvingWatch(int patience) : patience_(patience) {}
  bool stalled(double value) {
    if (value < 0.5 * best_) {
      best_ = value;
      misses_ = 0;
      return false;
    }
    return ++misses_ >= patience_;
  }

 private:
  int patience_;
  double best_ = std::numeric_limits<double>::infinity();
  int misses_ = 0;
};

std::string formatResidual(double r) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2g", r);
  return text;
}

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

// The eigenpairs il..iu (1-based, ascending) of the symmetric matrix a, by LAPACK's MRRR
// (dsyevr): the wanted quarter of a 512 x 512 projected matrix in a fraction of the time of a
// full decomposition.
void symmetricEigenRange(Matrix& a, int il, int iu, Eigen::VectorXd& values, Matrix& vectors) {
  const int n = static_cast<int>(a.rows()), lda = n, count = iu - il + 1;
  values.resize(n);
  vectors.resize(n, count);
  Eigen::VectorXi support(2 * count);
  int found = 0, info = 0, lwork = -1, liwork = -1, iwork_query = 0;
  double work_query = 0, vl = 0, vu = 0, abstol = 0;
  const char jobz = 'V', range = 'I', uplo = 'L';
  dsyevr_(&jobz, &range, &uplo, &n, a.data(), &lda, &vl, &vu, &il, &iu, &abstol, &found, values.data(), vectors.data(), &n, support.data(),
          &work_query, &lwork, &iwork_query, &liwork, &info);
  lwork = static_cast<int>(work_query);
  liwork = iwork_query;
  std::vector<double> work(static_cast<size_t>(lwork));
  std::vector<int> iwork(static_cast<size_t>(liwork));
  dsyevr_(&jobz, &range, &uplo, &n, a.data(), &lda, &vl, &vu, &il, &iu, &abstol, &found, values.data(), vectors.data(), &n, support.data(),
          work.data(), &lwork, iwork.data(), &liwork, &info);
  if (info != 0 || found != count) throw Error("Laplace-Beltrami: LAPACK dsyevr failed (info " + std::to_string(info) + ")");
  values.conservativeResize(count);
}

// Classical Gram-Schmidt, twice (twice is enough), of the block w against the M-orthonormal
// columns of `basis` [n, nv]; h [nv, b] gets the coefficients of the passes applied. The work is
// memory-bound (b = 16 columns against up to 528), so it runs over panels of rows that stay in
// cache: the first pass's update and the second pass's projection share one read of the basis,
// and the second update runs only when its coefficients are not negligible: two reads (three
// at most) instead of four. Panels run on our threads with one BLAS thread each, and the
// panels' partial products are summed in a fixed order (results do not depend on scheduling).
void gramSchmidtTwice(const Eigen::Ref<const Matrix>& basis, const Eigen::VectorXd& mass, Matrix& w, Matrix& h) {
  constexpr Eigen::Index kPanelRows = 512;
  constexpr double kSecondPassSkip = 1e-12;  // a loss of orthogonality this small costs no accuracy
  const Eigen::Index n = basis.rows(), nv = basis.cols(), b = w.cols();
  const Eigen::Index panels = (n + kPanelRows - 1) / kPanelRows;
  std::vector<Matrix> partial(static_cast<size_t>(panels), Matrix(nv, b));
  auto rows = [&](Eigen::Index p) { return std::pair(p * kPanelRows, std::min(kPanelRows, n - p * kPanelRows)); };
  auto project = [&](Eigen::Index p) {  // partial[p] = V_p^T M_p w_p
    const auto [r0, len] = rows(p);
    const Matrix mw = mass.segment(r0, len).asDiagonal() * w.middleRows(r0, len);
    gemm(true, false, 1.0, basis.middleRows(r0, len), mw, 0.0, partial[size_t(p)]);
  };
  auto sum = [&] {
    Matrix total = partial[0];
    for (size_t p = 1; p < partial.size(); ++p) total += partial[p];
    return total;
  };
  auto subtract = [&](Eigen::Index p, const Matrix& coefficients) {  // w_p -= V_p coefficients
    const auto [r0, len] = rows(p);
    auto wp = w.middleRows(r0, len);
    gemm(false, false, -1.0, basis.middleRows(r0, len), coefficients, 1.0, wp);
  };
  const ScopedBlasThreads one_blas_thread_each(1);
  tbb::parallel_for(Eigen::Index(0), panels, project);
  const Matrix h1 = sum();
  tbb::parallel_for(Eigen::Index(0), panels, [&](Eigen::Index p) {
    subtract(p, h1);
    project(p);
  });
  const Matrix h2 = sum();
  // The second pass's update only when its coefficients matter (the norm-ratio test of Daniel,
  // Gragg, Kaufman and Stewart almost always asks for it under shift-invert; these coefficients
  // come free): on armadillo 75 of 76 blocks had |h2_j| / |w_j|_M under 1e-13.
  const Eigen::RowVectorXd w_norms = (mass.asDiagonal() * w.cwiseAbs2()).colwise().sum().cwiseSqrt();
  bool second_update = false;
  for (Eigen::Index j = 0; j < b; ++j) second_update = second_update || !(h2.col(j).norm() <= kSecondPassSkip * w_norms[j]);
  if (!second_update) {
    h = h1;
    return;
  }
  tbb::parallel_for(Eigen::Index(0), panels, [&](Eigen::Index p) { subtract(p, h2); });
  h = h1 + h2;
}

}  // namespace

double explicitResiduals(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, const Eigen::Ref<const Eigen::MatrixXd>& y,
                         Eigen::MatrixXd& workspace, Eigen::VectorXd& lambda) {
  // One sparse product per column, in parallel: Eigen's L * Y with K columns at once took 0.39 s
  // per check inside the solver, this 0.14 s (timers, armadillo).
  const Eigen::Index k = y.cols();
  if (workspace.rows() != y.rows() || workspace.cols() < k) workspace.resize(y.rows(), k);
  lambda.resize(k);
  Eigen::VectorXd residual_squared(k);
  tbb::parallel_for(Eigen::Index(0), k, [&](Eigen::Index j) {
    auto lyj = workspace.col(j);
    lyj.noalias() = L * y.col(j);
    lambda[j] = y.col(j).dot(lyj);  // Rayleigh quotient (y is M-normalised)
    lyj -= lambda[j] * mass.cwiseProduct(y.col(j));
    residual_squared[j] = (lyj.array().square() / mass.array()).sum();
  });
  return std::sqrt(residual_squared.maxCoeff());
}

double attainableResidual(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, double ulps) {
  // 100 ulps of the Gershgorin bound (about twice lambda_max on the corpus): on libcgal-demo's
  // camel the solver reached 5 at its first explicit check, and 130 after 20 more restarts (the
  // kept Ritz vectors gather rounding). On armadillo the floor is 0.02 of the 1e-9 lambda_K asked
  // for, so it decides nothing there.
  Eigen::VectorXd row_sums = Eigen::VectorXd::Zero(L.rows());
  for (Eigen::Index c = 0; c < L.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, c); it; ++it) row_sums[it.row()] += std::abs(it.value());
  const double lambda_bound = (row_sums.array() / mass.array()).maxCoeff();
  return ulps * std::numeric_limits<double>::epsilon() * lambda_bound;
}

BlockKrylovResult lowestEigenpairs(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, int k,
                                   const BlockKrylovOptions& options) {
  // Krylov-Schur with blocks on the shift-invert operator Op = (L - sigma M)^-1 M, self-adjoint
  // in the M inner product: its largest eigenvalues theta = 1 / (lambda - sigma) are the wanted
  // lowest lambda. The projected matrix T = V^T M Op V is assembled from the Gram-Schmidt
  // coefficients (Op V_c = V h + Q R), so Op's images of the basis need not be kept: forming
  // T = V^T M Z and Z S explicitly was 40% of the time on armadillo (25K vertices, K = 256).
  const Eigen::Index n = L.rows();
  const int b = std::max(1, std::min(options.block_size, k));
  // Basis of about 2K vectors (ARPACK's and Spectra's default), K + b kept at a restart. Larger
  // bases or keeping more converged no faster on armadillo (25K vertices, K = 256).
  auto whole_blocks = [b](Eigen::Index x) { return (x + b - 1) / b * b; };
  const Eigen::Index keep = whole_blocks(k + b);
  const Eigen::Index m_max = whole_blocks(std::max<Eigen::Index>(2 * k, keep + 2 * b));
  if (m_max + b > n) throw Error("Laplace-Beltrami: mesh too small for the block solver");

  // All BLAS calls single-threaded, the work split over our own threads where it pays: between
  // multi-threaded calls OpenBLAS's idle workers spin in sched_yield, and on armadillo that was
  // 28% of the solver's CPU samples, taken from the Gram-Schmidt's threads.
  const ScopedBlasThreads one_blas_thread(1);
  Eigen::SparseMatrix<double> shifted = L;
  for (Eigen::Index i = 0; i < n; ++i) shifted.coeffRef(i, i) -= options.shift * mass[i];
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> solver(shifted);
  if (solver.info() != Eigen::Success) throw Error("Laplace-Beltrami: L - sigma M is not positive definite (broken mesh?)");

  BlockKrylovResult result;
  std::mt19937 rng(12345);
  std::normal_distribution<double> normal;
  Matrix v(n, m_max + b);
  Matrix t = Matrix::Zero(m_max + b, m_max);  // T's column block c: the coefficients of Op V_c
  {
    Matrix start(n, b);
    for (Eigen::Index j = 0; j < b; ++j)
      for (Eigen::Index i = 0; i < n; ++i) start(i, j) = normal(rng);
    orthonormalizeBlock(start, mass, rng);
    v.leftCols(b) = start;
  }
  Eigen::Index nv = b;  // columns of V; T holds the coefficients of all but the last block
  // The Ritz vectors and their images under L (54 and 51 MB on armadillo) are over glibc's
  // 32 MiB mmap ceiling: allocated per restart, their pages were faulted in anew every time.
  Matrix y(n, keep), ly(n, k);
  const double attainable = attainableResidual(L, mass, options.attainable_ulps);
  HalvingWatch estimates(2 * options.stagnant_checks), residuals(options.stagnant_checks);

  for (result.restarts = 0; result.restarts <= options.max_restarts; ++result.restarts) {
    while (nv <= m_max) {  // expand block c = nv - b: V gets block nv
      throwIfInterrupted();  // SIGINT/SIGTERM: stop within one block (tens of ms), not at the end
      const Eigen::Index c = nv - b;
      Matrix w = solver.solve(mass.asDiagonal() * v.middleCols(c, b));
      Matrix h;
      gramSchmidtTwice(v.leftCols(nv), mass, w, h);
      Matrix q = w;
      orthonormalizeBlock(q, mass, rng);
      Matrix r(b, b);
      const Matrix mw_final = mass.asDiagonal() * w;
      gemm(true, false, 1.0, q, mw_final, 0.0, r);
      t.block(0, c, nv, b) = h;
      t.block(nv, c, b, b) = r;
      v.middleCols(nv, b) = q;
      nv += b;
    }
    const Eigen::Index m = nv - b;
    Matrix tm = 0.5 * (t.topLeftCorner(m, m) + t.topLeftCorner(m, m).transpose());
    Eigen::VectorXd theta_ascending;
    Matrix s_ascending;
    symmetricEigenRange(tm, int(m - keep + 1), int(m), theta_ascending, s_ascending);
    Matrix s(m, keep);
    Eigen::VectorXd theta(keep);
    for (Eigen::Index j = 0; j < keep; ++j) {  // largest theta (lowest lambda) first
      s.col(j) = s_ascending.col(keep - 1 - j);
      theta[j] = theta_ascending[keep - 1 - j];
    }
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 2048), [&](const tbb::blocked_range<Eigen::Index>& rows) {
      auto yp = y.middleRows(rows.begin(), rows.size());  // Y = V S, by panels of rows
      gemm(false, false, 1.0, v.leftCols(m).middleRows(rows.begin(), rows.size()), s, 0.0, yp);
    });

    // The Krylov-Schur residuals |Op y - theta y|_M = |R_last s_last| cost nothing; the explicit
    // check (L Y is a sparse product with K right-hand sides) runs once they are small. On
    // armadillo the explicit residual was 50-90 times the estimate at every restart.
    const Matrix coupling = t.block(m, m - b, b, b) * s.bottomRows(b);  // R_last S_last
    double estimate = 0;
    for (int j = 0; j < k; ++j) estimate = std::max(estimate, coupling.col(j).norm() / std::abs(theta[j]));
    // Below 1e-12 the estimates are rounding noise: only the explicit check can tell more.
    // Until then they must keep halving (they fell by 1e3-1e4 per restart on every mesh of the
    // corpus before converging).
    const bool estimate_converged = estimate <= std::max(options.tolerance, 1e-12);
    if (!estimate_converged && estimates.stalled(estimate))
      throw EigenSolveStalled("Laplace-Beltrami: the block eigensolver stagnated at estimated residual " + formatResidual(estimate) +
                              " after " + std::to_string(result.restarts + 1) + " restarts");
    double worst = std::numeric_limits<double>::infinity();
    Eigen::VectorXd lambda;
    // Every fourth restart and the last one check anyway, so that an estimate that misjudges
    // convergence costs restarts, never the result.
    if (estimate_converged || result.restarts % 4 == 3 || result.restarts == options.max_restarts) {
      // Converged when the explicit residuals |L y - lambda M y|_{M^-1} of all k are small.
      const double worst_absolute = explicitResiduals(L, mass, y.leftCols(k), ly, lambda);
      const double lambda_k = std::max(std::abs(lambda.maxCoeff()), 1e-300);
      worst = worst_absolute / lambda_k;
      result.max_residual = worst;
      result.attainable_residual = attainable / lambda_k;
      if (estimate_converged && worst_absolute <= attainable) worst = 0;  // as good as the arithmetic allows
      // Stagnation: the estimates say converged but the explicit residual stopped falling (it
      // can even grow: the kept Ritz vectors gather rounding at every restart).
      if (estimate_converged && worst > options.tolerance && residuals.stalled(worst))
        throw EigenSolveStalled("Laplace-Beltrami: the block eigensolver stagnated at residual " + formatResidual(worst) +
                                " (attainable " + formatResidual(attainable / lambda_k) + ") after " +
                                std::to_string(result.restarts + 1) + " restarts");
    }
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
    // Thick restart: Op Y = Y Theta + V_tail (R_last S_last), with V_tail the last block,
    // orthogonal to all of V_m and so to Y.
    const Matrix tail = v.middleCols(m, b);
    v.leftCols(keep) = y;
    v.middleCols(keep, b) = tail;
    t.setZero();
    t.topLeftCorner(keep, keep).diagonal() = theta;
    t.block(keep, 0, b, keep) = coupling;
    nv = keep + b;
  }
  throw EigenSolveStalled("Laplace-Beltrami: the block eigensolver did not converge in " + std::to_string(options.max_restarts) +
                          " restarts (residual " + formatResidual(result.max_residual) + ")");
}

}  // namespace canomap::detail
