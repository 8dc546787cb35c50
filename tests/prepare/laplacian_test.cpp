#include <gtest/gtest.h>

#include <numeric>

#include "canomap/prepare/geodesics.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

// A planar parallelogram, sheared so that its triangles are obtuse (as scan triangles often are):
// exact geodesic distances are Euclidean distances.
TriangleMesh shearedGrid(int n, double shear) {
  TriangleMesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.vertices.row(j * (n + 1) + i) << (i + shear * j) / n, double(j) / n, 0.0;
  m.faces.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      m.faces.row(f++) << a, b, c;  // the short diagonal b-c is the non-Delaunay one for shear > 0
      m.faces.row(f++) << b, d, c;
    }
  return m;
}

double meanRelativeError(const Eigen::MatrixXd& d, const TriangleMesh& m, const std::vector<int>& sources) {
  double sum = 0;
  int64_t count = 0;
  for (size_t j = 0; j < sources.size(); ++j)
    for (Eigen::Index i = 0; i < m.vertexCount(); ++i) {
      const double exact = (m.vertices.row(i) - m.vertices.row(sources[j])).norm();
      if (exact <= 0) continue;
      sum += std::abs(d(i, static_cast<Eigen::Index>(j)) - exact) / exact;
      ++count;
    }
  return sum / count;
}

TEST(Laplacian, RowsSumToZeroAndMassIsArea) {
  const TriangleMesh sphere = test::icosphere(3, 2.0);
  const Laplacian lap = buildLaplacian(sphere.vertices, sphere.faces);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(sphere.vertexCount());
  EXPECT_LT((lap.stiffness * ones).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(lap.mass.sum(), surfaceArea(sphere.vertices, sphere.faces), 1e-9);
  EXPECT_LT((Eigen::MatrixXd(lap.stiffness) - Eigen::MatrixXd(lap.stiffness).transpose()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Laplacian, IntrinsicDelaunayHasNoNegativeWeights) {
  // A closed surface (no boundary edges, whose weights may stay negative) with obtuse triangles:
  // an icosphere stretched six times along x.
  TriangleMesh grid = test::icosphere(3, 1.0);
  grid.vertices.col(0) *= 6.0;
  LaplacianOptions plain;
  plain.intrinsic_delaunay = false;
  const Laplacian cotan = buildLaplacian(grid.vertices, grid.faces, plain);
  const Laplacian delaunay = buildLaplacian(grid.vertices, grid.faces);
  auto negativeWeights = [](const Laplacian& l) {
    int count = 0;
    for (int k = 0; k < l.stiffness.outerSize(); ++k)
      for (Eigen::SparseMatrix<double>::InnerIterator it(l.stiffness, k); it; ++it)
        if (it.row() != it.col() && it.value() > 1e-12) ++count;  // off-diagonal = -weight
    return count;
  };
  EXPECT_GT(negativeWeights(cotan), 100);
  EXPECT_EQ(negativeWeights(delaunay), 0);
  EXPECT_GT(delaunay.flips, 0);
  EXPECT_NEAR(delaunay.mass.sum(), cotan.mass.sum(), 1e-12);  // same surface, same area
}

TEST(Laplacian, IntrinsicDelaunayFixesGeodesicsOnObtuseTriangles) {
  const TriangleMesh grid = shearedGrid(40, 1.6);
  const std::vector<int> sources = {0, 20 * 41 + 20, 41 * 41 - 1, 300};
  LaplacianOptions plain;
  plain.intrinsic_delaunay = false;
  const double err_cotan = meanRelativeError(HeatGeodesicSolver(buildLaplacian(grid.vertices, grid.faces, plain)).distances(sources), grid, sources);
  const double err_delaunay = meanRelativeError(HeatGeodesicSolver(buildLaplacian(grid.vertices, grid.faces)).distances(sources), grid, sources);
  std::printf("sheared grid geodesics: plain cotan %.2f%%, intrinsic Delaunay %.2f%%\n", 100 * err_cotan, 100 * err_delaunay);
  EXPECT_LT(err_delaunay, 0.02);
  EXPECT_GT(err_cotan, 2 * err_delaunay);
}

TEST(Components, CountsDisconnectedPieces) {
  TriangleMesh a = test::icosphere(1), b = test::icosphere(1);
  Faces faces(a.faceCount() * 2, 3);
  faces << a.faces, (b.faces.array() + static_cast<int>(a.vertexCount())).matrix();
  const Components c = connectedComponents(2 * a.vertexCount(), faces);
  EXPECT_EQ(c.count, 2);
  EXPECT_EQ(c.label[0], 0);
  EXPECT_EQ(c.label[a.vertexCount()], 1);
}

TEST(HeatGeodesics, OtherComponentsAreInfinitelyFar) {
  TriangleMesh a = test::icosphere(2), both;
  both.vertices.resize(2 * a.vertexCount(), 3);
  both.vertices << a.vertices, (a.vertices.array() + 5.0).matrix();
  both.faces.resize(2 * a.faceCount(), 3);
  both.faces << a.faces, (a.faces.array() + static_cast<int>(a.vertexCount())).matrix();
  const Eigen::VectorXd d = heatGeodesics(both.vertices, both.faces, 0);
  EXPECT_EQ(d[0], 0.0);
  EXPECT_TRUE(std::isfinite(d[a.vertexCount() - 1]));
  EXPECT_TRUE(std::isinf(d[a.vertexCount()]));
  EXPECT_NEAR(d.head(a.vertexCount()).maxCoeff(), M_PI, 0.05 * M_PI);  // antipode of the unit sphere
}

}  // namespace
}  // namespace canomap
