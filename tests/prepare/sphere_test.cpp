// The sphere: the Laplace-Beltrami spectrum l(l+1)/r^2 with multiplicities 2l+1, and geodesic
// distances equal to great-circle arcs. Both references are analytic.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "canomap/prepare/geodesics.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "canomap/prepare/lbo.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

TEST(Sphere, LboSpectrumMatchesSphericalHarmonics) {
  const double radius = 0.15;  // a mug-sized object, in metres
  const TriangleMesh sphere = test::icosphere(5, radius);
  ASSERT_EQ(sphere.vertexCount(), 10242);
  const Laplacian lap = buildLaplacian(sphere.vertices, sphere.faces);
  LboOptions options;
  options.eigenpairs = 36;
  // The sphere's eigenvalues are exactly multiple (up to 11 here): the default block solver
  // finds every copy; single-vector Lanczos (Spectra) can miss one at the cluster's edge.
  const LboBasis lbo = computeLbo(lap, options);
  ASSERT_EQ(lbo.solver, "block-krylov");
  ASSERT_EQ(lbo.eigenvalues.size(), 36);
  EXPECT_LT(std::abs(lbo.eigenvalues[0]) * radius * radius, 1e-8);
  double worst = 0;
  int index = 1;
  for (int l = 1; l <= 5; ++l) {
    const double expected = l * (l + 1) / (radius * radius);
    for (int m = 0; m < 2 * l + 1; ++m, ++index) {
      const double rel = std::abs(lbo.eigenvalues[index] - expected) / expected;
      worst = std::max(worst, rel);
      EXPECT_LT(rel, 0.01) << "eigenvalue " << index << " (l = " << l << "): " << lbo.eigenvalues[index] << " vs " << expected;
    }
  }
  RecordProperty("worst_relative_eigenvalue_error", std::to_string(worst));
  std::printf("sphere LBO: worst relative error of the first 36 eigenvalues %.4f%%\n", 100 * worst);

  // M-orthonormal: Phi^T M Phi = I.
  const Eigen::MatrixXd gram = lbo.basis.transpose() * lap.mass.asDiagonal() * lbo.basis;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(36, 36)).cwiseAbs().maxCoeff(), 1e-8);
  // Eigen-residual |L phi - lambda M phi| small against |L phi|.
  for (int k = 1; k < 36; ++k) {
    const Eigen::VectorXd lphi = lap.stiffness * lbo.basis.col(k);
    const Eigen::VectorXd r = lphi - lbo.eigenvalues[k] * lap.mass.asDiagonal() * lbo.basis.col(k);
    EXPECT_LT(r.norm() / lphi.norm(), 1e-6) << "eigenpair " << k;
  }
}

TEST(Sphere, HeatGeodesicsMatchGreatCircles) {
  const double radius = 1.0;
  const TriangleMesh sphere = test::icosphere(5, radius);
  const Laplacian lap = buildLaplacian(sphere.vertices, sphere.faces);
  const HeatGeodesicSolver solver(lap);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(sphere.vertexCount()) - 1);
  std::vector<int> sources(64);
  for (int& s : sources) s = pick(rng);
  const Eigen::MatrixXd d = solver.distances(sources);
  std::vector<double> rel;
  for (size_t j = 0; j < sources.size(); ++j) {
    const Eigen::Vector3d p = sphere.vertices.row(sources[j]).normalized();
    for (Eigen::Index i = 0; i < sphere.vertexCount(); ++i) {
      if (i == sources[j]) continue;
      const double exact = radius * std::acos(std::clamp(p.dot(sphere.vertices.row(i).normalized()), -1.0, 1.0));
      rel.push_back(std::abs(d(i, static_cast<Eigen::Index>(j)) - exact) / exact);
    }
  }
  std::sort(rel.begin(), rel.end());
  const double mean = std::accumulate(rel.begin(), rel.end(), 0.0) / rel.size();
  const double p95 = rel[static_cast<size_t>(0.95 * rel.size())];
  std::printf("sphere geodesics: mean relative error %.3f%%, p95 %.3f%% over %zu pairs\n", 100 * mean, 100 * p95, rel.size());
  EXPECT_LT(mean, 0.01);
  EXPECT_LT(p95, 0.025);
}

}  // namespace
}  // namespace canomap
