// Models made of several pieces get one connected canonical surface (CGAL's alpha wrap): finite
// geodesics between every pair of vertices, equal to CGAL's exact shortest paths on the wrapped
// surface, and, for two intersecting spheres, to the analytic length over the union's surface.
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>

#include <cmath>
#include <numbers>

#include "../../prepare/src/cgal_mesh.hpp"
#include "canomap/core/bundle.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/prepare/prepare.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

using Kernel = detail::CgalKernel;
using SurfaceMesh = detail::CgalSurfaceMesh;
using ShortestPath = CGAL::Surface_mesh_shortest_path<CGAL::Surface_mesh_shortest_path_traits<Kernel, SurfaceMesh>>;

// Two spheres of radius r whose centres are d apart on x, as one triangle soup.
TriangleMesh twoSpheres(double r, double d, int level = 4) {
  const TriangleMesh s = test::icosphere(level, r);
  TriangleMesh out;
  const Eigen::Index n = s.vertexCount(), f = s.faceCount();
  out.vertices.resize(2 * n, 3);
  out.faces.resize(2 * f, 3);
  for (int k = 0; k < 2; ++k) {
    out.vertices.middleRows(k * n, n) = s.vertices;
    out.vertices.middleRows(k * n, n).col(0).array() += (k == 0 ? -0.5 : 0.5) * d;
    out.faces.middleRows(k * f, f) = s.faces.array() + int32_t(k * n);
  }
  return out;
}

PrepareOptions quickOptions() {
  PrepareOptions o;
  o.lbo_eigenpairs = 32;
  o.show_progress = false;
  o.frame = FrameMode::Keep;
  return o;
}

struct GeodesicCheck {
  double mean_relative_error = 0;
  int64_t infinite = 0;
};

// Heat geodesics of the bundle against CGAL's exact ones on its canonical mesh, from a few sources.
GeodesicCheck compareWithExact(const ObjectBundle& bundle, int sources) {
  const TriangleMesh mesh = bundle.canonicalMesh();
  const auto geodesics = bundle.geodesics();
  const int64_t n = mesh.vertexCount();
  GeodesicCheck check;
  check.infinite = test::infiniteGeodesics(bundle.dir());  // every pair finite
  std::vector<float> row(static_cast<size_t>(n));
  const SurfaceMesh sm = detail::toCgalSurfaceMesh(mesh);
  ShortestPath exact(sm);
  double sum = 0;
  int64_t count = 0;
  for (int s = 0; s < sources; ++s) {
    const int32_t source = static_cast<int32_t>((int64_t(s) * 7919) % n);
    exact.clear();
    exact.add_source_point(SurfaceMesh::Vertex_index(uint32_t(source)));
    geodesics->row(source, row.data());
    for (int64_t i = 0; i < n; i += 3) {
      const double d = exact.shortest_distance_to_source_points(SurfaceMesh::Vertex_index(uint32_t(i))).first;
      if (d < 10 * bundle.diameterM() / std::sqrt(double(n))) continue;  // the heat method's error is near the source
      sum += std::abs(row[size_t(i)] - d) / d;
      ++count;
    }
  }
  check.mean_relative_error = sum / double(count);
  return check;
}

TEST(Wrap, IntersectingSpheresGetOneSurfaceWithAnalyticGeodesics) {
  // Centres 1.1 radii apart: the union is a peanut (at exactly one radius, icosphere vertices
  // of the two would coincide and weld into pinch points).
  const double r = 0.1, d = 0.11;
  const auto dir = test::scratchDir("wrap_spheres");
  writePly(dir / "spheres.ply", twoSpheres(r, d), false);
  PrepareOptions o = quickOptions();
  o.max_canonical_vertices = 4000;  // the wrap (about 9K vertices) simplified, as a scan's would be
  prepareObject(dir / "spheres.ply", dir / "bundle", o);
  const ObjectBundle bundle = ObjectBundle::open(dir / "bundle");
  EXPECT_EQ(bundle.info()["topology"]["components"].get<int>(), 2);
  ASSERT_FALSE(bundle.info()["canonical"]["wrap"].is_null());
  const TriangleMesh mesh = bundle.canonicalMesh();
  const TopologyReport t = analyzeTopology(mesh.vertexCount(), mesh.faces);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_EQ(t.non_manifold_edges, 0);
  EXPECT_EQ(t.euler_characteristic, 2);

  const GeodesicCheck check = compareWithExact(bundle, 6);
  EXPECT_EQ(check.infinite, 0);
  EXPECT_LT(check.mean_relative_error, 0.02);

  // Far pole to far pole: down one sphere's meridian to the circle where they meet, up the
  // other's. The wrap lies `offset` outside the spheres.
  const double offset = bundle.info()["canonical"]["wrap"]["offset_m"].get<double>();
  const double rw = r + offset;
  const double analytic = 2 * rw * (std::numbers::pi - std::acos(d / (2 * rw)));
  Eigen::Index west = 0, east = 0;
  mesh.vertices.col(0).minCoeff(&west);
  mesh.vertices.col(0).maxCoeff(&east);
  const double heat = bundle.geodesics()->at(int32_t(west), int32_t(east));
  std::printf("two spheres: %lld wrap vertices, pole to pole %.5f m (analytic %.5f m, %.2f%%), heat vs CGAL exact mean %.2f%%\n",
              (long long)mesh.vertexCount(), heat, analytic, 100 * (heat - analytic) / analytic, 100 * check.mean_relative_error);
  EXPECT_NEAR(heat, analytic, 0.02 * analytic);
}

TEST(Wrap, SpiderPiecesBecomeOneSurfaceEveryRenderVertexMapsNearby) {
  const auto dir = test::scratchDir("wrap_spider");
  PrepareOptions o = quickOptions();
  o.target_diameter_m = 0.3;
  o.max_canonical_vertices = 5000;
  prepareObject(test::assimpModelDir() / "OBJ" / "spider.obj", dir / "bundle", o);
  const ObjectBundle bundle = ObjectBundle::open(dir / "bundle", true);
  EXPECT_EQ(bundle.info()["topology"]["components"].get<int>(), 18);
  const TriangleMesh mesh = bundle.canonicalMesh();
  const TopologyReport t = analyzeTopology(mesh.vertexCount(), mesh.faces);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_EQ(t.non_manifold_edges, 0);
  const GeodesicCheck check = compareWithExact(bundle, 6);
  EXPECT_EQ(check.infinite, 0);
  EXPECT_LT(check.mean_relative_error, 0.04);  // thin legs a few triangles around: the heat method's coarse-mesh error
  // Every render vertex, of every piece, maps to a canonical vertex near it.
  const TriangleMesh render = bundle.renderMesh();
  const std::vector<int32_t> map = bundle.renderToCanonical(render.vertexCount());
  double worst = 0;
  for (Eigen::Index i = 0; i < render.vertexCount(); ++i)
    worst = std::max(worst, (render.vertices.row(i) - mesh.vertices.row(map[size_t(i)])).norm());
  const double spacing = std::sqrt(4 * bundle.info()["area_m2"].get<double>() / double(mesh.vertexCount()));
  std::printf("spider: %lld wrap vertices, heat vs CGAL exact mean %.2f%%, farthest render vertex %.4f m from its canonical one (spacing %.4f m)\n",
              (long long)mesh.vertexCount(), 100 * check.mean_relative_error, worst, spacing);
  EXPECT_LT(worst, 3 * spacing);
}

TEST(Wrap, OnePieceMeshKeepsItsOwnSurfaceByDefault) {
  const auto dir = test::scratchDir("wrap_one_piece");
  const TriangleMesh sphere = test::icosphere(3, 0.1);
  writePly(dir / "sphere.ply", sphere, false);
  prepareObject(dir / "sphere.ply", dir / "auto", quickOptions());
  PrepareOptions never = quickOptions();
  never.wrap = WrapMode::Never;
  prepareObject(dir / "sphere.ply", dir / "never", never);
  const ObjectBundle a = ObjectBundle::open(dir / "auto"), b = ObjectBundle::open(dir / "never");
  EXPECT_TRUE(a.info()["canonical"]["wrap"].is_null());
  const TriangleMesh ma = a.canonicalMesh(), mb = b.canonicalMesh();
  EXPECT_TRUE(ma.vertices.isApprox(sphere.vertices, 1e-6));  // canonical.ply holds float32
  EXPECT_EQ(ma.vertices, mb.vertices);
  EXPECT_EQ(ma.faces, mb.faces);
  EXPECT_EQ(a.info()["files"], b.info()["files"]);  // byte-identical arrays (checksums)
}

TEST(Wrap, FloatersAreDroppedAndFarApartPiecesBridged) {
  const auto dir = test::scratchDir("wrap_floaters");
  // A sphere and a speck 0.02% of its area, far away: the speck goes, the sphere keeps its mesh.
  TriangleMesh model = twoSpheres(0.1, 0.5, 3);
  const Eigen::Index half = model.vertexCount() / 2;
  model.vertices.bottomRows(half).rowwise() -= Eigen::RowVector3d(0.25, 0, 0);
  model.vertices.bottomRows(half) *= 0.015;
  model.vertices.bottomRows(half).rowwise() += Eigen::RowVector3d(0.4, 0, 0);
  writePly(dir / "speck.ply", model, false);
  prepareObject(dir / "speck.ply", dir / "speck", quickOptions());
  const ObjectBundle speck = ObjectBundle::open(dir / "speck");
  EXPECT_EQ(speck.info()["cleanup"]["floaters_dropped"].get<int>(), 1);
  EXPECT_TRUE(speck.info()["canonical"]["wrap"].is_null());
  EXPECT_EQ(speck.vertexCount(), half);
  // Two equal spheres far apart: alpha grows until one wrap holds both (bridged), and says so.
  writePly(dir / "apart.ply", twoSpheres(0.1, 0.3, 3), false);
  PrepareOptions o = quickOptions();
  o.max_canonical_vertices = 1500;
  const PrepareReport report = prepareObject(dir / "apart.ply", dir / "apart", o);
  const ObjectBundle apart = ObjectBundle::open(dir / "apart");
  EXPECT_GT(apart.info()["canonical"]["wrap"]["alpha_doublings"].get<int>(), 0);
  EXPECT_TRUE(std::any_of(report.warnings.begin(), report.warnings.end(),
                          [](const std::string& w) { return w.find("it grew") != std::string::npos; }));
  const TriangleMesh mesh = apart.canonicalMesh();
  EXPECT_EQ(analyzeTopology(mesh.vertexCount(), mesh.faces).components, 1);
  EXPECT_TRUE(std::isfinite(apart.geodesics()->at(0, int32_t(mesh.vertexCount() - 1))));
}

}  // namespace
}  // namespace canomap
