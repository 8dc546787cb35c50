// A real scan (armadillo.off from libcgal-demo, 26K vertices): heat geodesics against CGAL's exact
// shortest paths, and the Spectra eigensolver against a dense solver on a 2K-vertex simplification.
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>

#include <numeric>
#include <random>
#include <thread>

#include "../../prepare/src/block_lanczos.hpp"
#include "../../prepare/src/cgal_mesh.hpp"
#include "../../prepare/src/steps.hpp"
#include "canomap/prepare/geodesics.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "canomap/prepare/lbo.hpp"
#include "canomap/core/mesh_io.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

using Kernel = detail::CgalKernel;
using SurfaceMesh = detail::CgalSurfaceMesh;
using ShortestPath = CGAL::Surface_mesh_shortest_path<CGAL::Surface_mesh_shortest_path_traits<Kernel, SurfaceMesh>>;

TriangleMesh armadillo() { return loadMesh(test::cgalMeshDir() / "armadillo.off"); }

TEST(Armadillo, HeatGeodesicsMatchCgalExactShortestPaths) {
  const TriangleMesh mesh = armadillo();
  ASSERT_EQ(mesh.vertexCount(), 26002);
  const SurfaceMesh sm = detail::toCgalSurfaceMesh(mesh);
  ASSERT_EQ(static_cast<Eigen::Index>(sm.number_of_faces()), mesh.faceCount());

  std::mt19937 rng(2024);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(mesh.vertexCount()) - 1);
  std::vector<int> sources(20);
  for (int& s : sources) s = pick(rng);

  const Laplacian lap = buildLaplacian(mesh.vertices, mesh.faces);
  const Eigen::MatrixXd heat = HeatGeodesicSolver(lap).distances(sources);

  // CGAL's exact distances: ~10 s per source here, so the sources are split over the cores.
  Eigen::MatrixXd exact(mesh.vertexCount(), static_cast<Eigen::Index>(sources.size()));
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t j; (j = next.fetch_add(1)) < sources.size();) {
      ShortestPath sp(sm);
      sp.add_source_point(SurfaceMesh::Vertex_index(sources[j]));
      for (auto v : sm.vertices()) exact(v.idx(), static_cast<Eigen::Index>(j)) = sp.shortest_distance_to_source_points(v).first;
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < std::max(1u, std::thread::hardware_concurrency()); ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();

  double sum = 0;
  int64_t count = 0;
  for (Eigen::Index j = 0; j < exact.cols(); ++j)
    for (Eigen::Index i = 0; i < exact.rows(); ++i) {
      if (i == sources[j] || exact(i, j) <= 0) continue;
      sum += std::abs(heat(i, j) - exact(i, j)) / exact(i, j);
      ++count;
    }
  const double mean = sum / count;
  std::printf("armadillo geodesics vs CGAL exact: mean relative error %.3f%% over %lld pairs (20 sources)\n", 100 * mean, (long long)count);
  EXPECT_LT(mean, 0.015);

  // Plain cotan weights on the same mesh, for the record (the intrinsic Delaunay Laplacian is the default).
  LaplacianOptions plain;
  plain.intrinsic_delaunay = false;
  const Eigen::MatrixXd cotan = HeatGeodesicSolver(buildLaplacian(mesh.vertices, mesh.faces, plain)).distances(sources);
  double sum_cotan = 0;
  for (Eigen::Index j = 0; j < exact.cols(); ++j)
    for (Eigen::Index i = 0; i < exact.rows(); ++i)
      if (i != sources[j] && exact(i, j) > 0) sum_cotan += std::abs(cotan(i, j) - exact(i, j)) / exact(i, j);
  std::printf("  (plain cotan Laplacian: %.3f%%)\n", 100 * sum_cotan / count);
}

TEST(Armadillo, EigenvaluesAgreeWithDenseSolver) {
  const TriangleMesh full = armadillo();
  const TriangleMesh mesh = detail::simplifyMesh(full.vertices, full.faces, 2000);
  ASSERT_LE(mesh.vertexCount(), 2000);
  ASSERT_GE(mesh.vertexCount(), 1900);
  const Laplacian lap = buildLaplacian(mesh.vertices, mesh.faces);
  LboOptions options;
  options.eigenpairs = 256;
  options.solver = EigenSolverKind::Dense;
  const LboBasis dense = computeLbo(lap, options);
  options.solver = EigenSolverKind::Spectra;
  const LboBasis spectra = computeLbo(lap, options);
  options.solver = EigenSolverKind::BlockKrylov;
  const LboBasis sparse = computeLbo(lap, options);  // the default for large meshes
  ASSERT_EQ(sparse.eigenvalues.size(), 256);
  double worst = 0, worst_spectra = 0;
  for (int k = 1; k < 256; ++k) {
    worst = std::max(worst, std::abs(sparse.eigenvalues[k] - dense.eigenvalues[k]) / dense.eigenvalues[k]);
    worst_spectra = std::max(worst_spectra, std::abs(spectra.eigenvalues[k] - dense.eigenvalues[k]) / dense.eigenvalues[k]);
  }
  std::printf("armadillo (%lld vertices): eigenvalues vs the dense solver, worst relative difference %.2e (block Krylov), %.2e (Spectra)\n",
              (long long)mesh.vertexCount(), worst, worst_spectra);
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(worst_spectra, 1e-6);
  const Eigen::MatrixXd gram = sparse.basis.transpose() * lap.mass.asDiagonal() * sparse.basis;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(256, 256)).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(std::abs(sparse.eigenvalues[0]), 1e-6 * sparse.eigenvalues[1]);
  // Same eigenspaces: for well-separated eigenvalues, |<phi_sparse, phi_dense>_M| = 1.
  int compared = 0;
  for (int k = 1; k + 1 < 256; ++k) {
    const double gap = std::min(dense.eigenvalues[k] - dense.eigenvalues[k - 1], dense.eigenvalues[k + 1] - dense.eigenvalues[k]);
    if (gap < 0.02 * dense.eigenvalues[k]) continue;
    const double dot = sparse.basis.col(k).dot(lap.mass.asDiagonal() * dense.basis.col(k));
    EXPECT_NEAR(std::abs(dot), 1.0, 1e-4) << "eigenvector " << k;
    ++compared;
  }
  EXPECT_GT(compared, 20);
}


// libcgal-demo's camel (9,770 vertices) has triangles 5e5 times smaller in area than others:
// lambda_max / lambda_K is 7.7e6, and a residual of 1e-9 lambda_K is below what double
// arithmetic reaches (the solver used to spin for 1,000 restarts and fail). It converges to the
// attainable floor in a few restarts, with eigenvalues equal to Spectra's.
TEST(Camel, BlockSolverReachesTheAttainableResidualOnAWideRangeOfTriangleSizes) {
  const TriangleMesh mesh = loadMesh(test::cgalMeshDir() / "camel.off");
  const Laplacian lap = buildLaplacian(mesh.vertices, mesh.faces);
  LboOptions options;
  options.eigenpairs = 256;
  const LboBasis ours = computeLbo(lap, options);
  EXPECT_EQ(ours.solver, "block-krylov");
  EXPECT_TRUE(ours.fallback.empty()) << ours.fallback;
  EXPECT_LE(ours.iterations, 6);
  EXPECT_GT(ours.max_residual, options.block_tolerance);  // the case this test is about
  EXPECT_LE(ours.max_residual, ours.attainable_residual);
  options.solver = EigenSolverKind::Spectra;
  const LboBasis reference = computeLbo(lap, options);
  double worst = 0;
  for (int k = 1; k < 256; ++k)
    worst = std::max(worst, std::abs(ours.eigenvalues[k] - reference.eigenvalues[k]) / reference.eigenvalues[k]);
  std::printf("camel: residual %.2g (attainable %.2g) in %d restarts; eigenvalues vs Spectra %.2e\n", ours.max_residual,
              ours.attainable_residual, ours.iterations, worst);
  EXPECT_LT(worst, 1e-8);
  const Eigen::MatrixXd gram = ours.basis.transpose() * lap.mass.asDiagonal() * ours.basis;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(256, 256)).cwiseAbs().maxCoeff(), 1e-8);
}

// A tolerance that cannot be met (and no floor for what the arithmetic reaches): the block solver
// notices within a few restarts, and Auto mode falls back to Spectra with the dense solver's answer.
TEST(Armadillo, StagnatingBlockSolveFallsBackToSpectra) {
  const TriangleMesh full = armadillo();
  const TriangleMesh mesh = detail::simplifyMesh(full.vertices, full.faces, 2000);
  const Laplacian lap = buildLaplacian(mesh.vertices, mesh.faces);
  detail::BlockKrylovOptions block;
  block.tolerance = 1e-20;
  block.attainable_ulps = 0;
  block.shift = -0.01 * 4 * 3.141592653589793 / lap.mass.sum();
  try {
    detail::lowestEigenpairs(lap.stiffness, lap.mass, 100, block);
    ADD_FAILURE() << "an unreachable tolerance converged";
  } catch (const detail::EigenSolveStalled& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("stagnated"), std::string::npos) << what;
    const int restarts = std::stoi(what.substr(what.find("after ") + 6));
    EXPECT_LE(restarts, 10) << what;
  }
  LboOptions options;
  options.eigenpairs = 100;
  options.solver = EigenSolverKind::Dense;
  const LboBasis dense = computeLbo(lap, options);
  options.solver = EigenSolverKind::Auto;
  options.block_tolerance = 1e-20;
  options.block_attainable_ulps = 0;
  const LboBasis fallback = computeLbo(lap, options);
  EXPECT_EQ(fallback.solver, "spectra");
  EXPECT_NE(fallback.fallback.find("stagnated"), std::string::npos) << fallback.fallback;
  double worst = 0;
  for (int k = 1; k < 100; ++k) worst = std::max(worst, std::abs(fallback.eigenvalues[k] - dense.eigenvalues[k]) / dense.eigenvalues[k]);
  EXPECT_LT(worst, 1e-6);
}

}  // namespace
}  // namespace canomap
