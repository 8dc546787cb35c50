#include "canomap/prepare/lbo.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/Dense>
#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <chrono>
#include <numbers>

#include "block_lanczos.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/threads.hpp"

namespace canomap {

namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// y = (L - sigma M)^-1 x through a supernodal Cholesky: the operator Spectra's shift-invert
// mode needs (its own wrapper uses SparseLU, several times slower on these matrices).
class CholmodShiftInvert {
 public:
  using Scalar = double;
  CholmodShiftInvert(const SparseMatrix& a, const SparseMatrix& b) : a_(a), b_(b) {}
  Eigen::Index rows() const { return a_.rows(); }
  Eigen::Index cols() const { return a_.cols(); }
  void set_shift(double sigma) {
    const SparseMatrix shifted = a_ - sigma * b_;
    solver_.compute(shifted);
    if (solver_.info() != Eigen::Success) throw Error("Laplace-Beltrami: L - sigma M is not positive definite (broken mesh?)");
  }
  void perform_op(const double* x_in, double* y_out) const {
    Eigen::Map<const Eigen::VectorXd> x(x_in, a_.rows());
    Eigen::Map<Eigen::VectorXd> y(y_out, a_.rows());
    y = solver_.solve(x);
  }

 private:
  const SparseMatrix& a_;
  const SparseMatrix& b_;
  Eigen::CholmodSupernodalLLT<SparseMatrix, Eigen::Lower> solver_;
};

void fixSigns(Eigen::MatrixXd& basis) {
  for (Eigen::Index k = 0; k < basis.cols(); ++k) {
    Eigen::Index imax;
    basis.col(k).cwiseAbs().maxCoeff(&imax);
    if (basis(imax, k) < 0) basis.col(k) *= -1.0;
  }
}

}  // namespace

LboBasis computeLbo(const Laplacian& lap, const LboOptions& options) {
  const Eigen::Index n = lap.vertexCount();
  if (n < 2) throw Error("Laplace-Beltrami: the mesh has fewer than 2 vertices");
  const int k = std::min<int>(options.eigenpairs, static_cast<int>(n - 1));
  const double area = lap.mass.sum();
  LboBasis out;
  out.shift = options.relative_shift * 4.0 * std::numbers::pi / area;

  const SparseMatrix mass = lap.massMatrix();

  EigenSolverKind kind = options.solver;
  if (kind == EigenSolverKind::Auto) kind = (n <= 600 || 4 * k >= n) ? EigenSolverKind::Dense : EigenSolverKind::BlockKrylov;

  auto spectra = [&] {
    CholmodShiftInvert op(lap.stiffness, mass);
    Spectra::SparseSymMatProd<double> bop(mass);
    const Eigen::Index ncv = std::min<Eigen::Index>(
        n, options.lanczos_vectors > k ? options.lanczos_vectors : std::max<Eigen::Index>(2 * k + 1, 20));
    const ScopedBlasThreads blas_threads(1);  // single-vector solves: BLAS threads only spin
    Spectra::SymGEigsShiftSolver<CholmodShiftInvert, Spectra::SparseSymMatProd<double>, Spectra::GEigsMode::ShiftInvert> eigs(
        op, bop, k, ncv, out.shift);
    eigs.init();
    eigs.compute(Spectra::SortRule::LargestMagn, options.max_iterations, options.tolerance, Spectra::SortRule::SmallestAlge);
    if (eigs.info() != Spectra::CompInfo::Successful)
      throw Error("Laplace-Beltrami: Spectra did not converge in " + std::to_string(options.max_iterations) + " iterations");
    out.eigenvalues = eigs.eigenvalues();
    out.basis = eigs.eigenvectors();
    out.iterations = static_cast<int>(eigs.num_iterations());
    out.solver = "spectra";
  };

  if (kind == EigenSolverKind::Dense) {
    const Eigen::MatrixXd l = Eigen::MatrixXd(lap.stiffness);
    const Eigen::MatrixXd m = Eigen::MatrixXd(mass);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(l, m);
    if (es.info() != Eigen::Success) throw Error("Laplace-Beltrami: dense eigensolver failed");
    out.eigenvalues = es.eigenvalues().head(k);
    out.basis = es.eigenvectors().leftCols(k);
    out.solver = "dense";
  } else if (kind == EigenSolverKind::BlockKrylov) {
    detail::BlockKrylovOptions bo;
    bo.block_size = options.block_size;
    bo.tolerance = options.block_tolerance;
    bo.attainable_ulps = options.block_attainable_ulps;
    bo.shift = out.shift;
    bo.max_restarts = options.max_iterations;
    const auto start = std::chrono::steady_clock::now();
    try {
      detail::BlockKrylovResult r = detail::lowestEigenpairs(lap.stiffness, lap.mass, k, bo);
      out.eigenvalues = std::move(r.eigenvalues);
      out.basis = std::move(r.eigenvectors);
      out.iterations = r.restarts;
      out.solver = "block-krylov";
      out.max_residual = r.max_residual;  // its convergence check, on these very vectors
      out.attainable_residual = r.attainable_residual;
    } catch (const detail::EigenSolveStalled& e) {
      if (options.solver != EigenSolverKind::Auto) throw;
      // Spectra's Lanczos converges on its own Ritz estimates, in the shift-inverted operator's
      // terms, where the wide eigenvalue range of such meshes does not limit the accuracy.
      out.fallback = e.what();
      out.fallback_after_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      spectra();
    }
  } else {
    spectra();
  }
  if (out.solver != "block-krylov") {
    Eigen::MatrixXd workspace;
    Eigen::VectorXd rayleigh;
    const double lambda_k = std::max(std::abs(out.eigenvalues.maxCoeff()), 1e-300);
    out.max_residual = detail::explicitResiduals(lap.stiffness, lap.mass, out.basis, workspace, rayleigh) / lambda_k;
    out.attainable_residual = detail::attainableResidual(lap.stiffness, lap.mass, options.block_attainable_ulps) / lambda_k;
  }
  fixSigns(out.basis);
  return out;
}

}  // namespace canomap
