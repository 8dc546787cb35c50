// objects/: the default object. The surface must be what prepare and the renderer expect of a good
// scan (one closed, 2-manifold, genus-0 piece), its texture coordinates valid, and the OBJ and GLB
// files must read back (assimp and tinygltf) as the mesh that was made.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <set>

#include "canomap/core/files.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/objects/turtle.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

// A coarser turtle than the default (alpha 5 mm: ~3.6K vertices) keeps the test at seconds.
TurtleOptions coarse() {
  TurtleOptions o;
  o.alpha_m = 0.005;
  o.texture_size = 512;
  return o;
}

namespace fs = std::filesystem;

std::set<std::array<float, 3>> positions(const Vertices& v) {
  std::set<std::array<float, 3>> out;
  for (int64_t i = 0; i < v.rows(); ++i) out.insert({float(v(i, 0)), float(v(i, 1)), float(v(i, 2))});
  return out;
}

TEST(Turtle, IsOneClosedManifoldGenusZeroSurfaceWithValidTextureCoordinates) {
  const TexturedScan t = makeTurtle(coarse());
  const TopologyReport topo = analyzeTopology(t.vertices.rows(), t.faces);
  EXPECT_EQ(topo.components, 1);
  EXPECT_EQ(topo.boundary_edges, 0);
  EXPECT_EQ(topo.non_manifold_edges, 0);
  EXPECT_EQ(topo.euler_characteristic, 2);  // a sphere's: no handles, no holes
  EXPECT_GT(t.vertices.rows(), 2000);
  ASSERT_EQ(t.corner_uv.rows(), 3 * t.faces.rows());
  EXPECT_GE(t.corner_uv.minCoeff(), 0.0f);
  EXPECT_LE(t.corner_uv.maxCoeff(), 1.0f);
  // Every face's texture triangle has area (no degenerate mapping).
  for (int64_t f = 0; f < t.faces.rows(); ++f) {
    const Eigen::Vector2f a = t.corner_uv.row(3 * f), b = t.corner_uv.row(3 * f + 1), c = t.corner_uv.row(3 * f + 2);
    ASSERT_GT(std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x()), 1e-8f) << "face " << f;
  }
  // The shape: longer (head to tail) than wide (flipper to flipper), wider than high, resting on z = 0.
  const Eigen::Vector3d lo = t.vertices.colwise().minCoeff(), hi = t.vertices.colwise().maxCoeff(), size = hi - lo;
  EXPECT_GT(size.x(), size.y());
  EXPECT_GT(size.y(), 2 * size.z());
  EXPECT_NEAR(lo.z(), 0.0, 0.01);
  EXPECT_NEAR(size.x(), 0.33, 0.03);
  // Mirror-symmetric geometry: y -> -y maps the vertex set onto itself within the triangle size.
  EXPECT_NEAR(lo.y(), -hi.y(), 0.004);
  // The texture decodes and is not flat: the fabric has patterns.
  const fs::path scratch = test::scratchDir("turtle_texture");
  writeFileAtomic(scratch / "t.jpg", t.texture_jpeg);
  const RgbImage tex = readPng(scratch / "t.jpg");
  EXPECT_GE(tex.width, 512);  // grown where 512 px cannot hold a 6 px cell per triangle
  EXPECT_EQ(tex.height, tex.width);
  std::set<int> hues;
  for (size_t i = 0; i + 2 < tex.pixels.size(); i += 3 * 97) hues.insert((tex.pixels[i] / 32) * 64 + (tex.pixels[i + 1] / 32) * 8 + tex.pixels[i + 2] / 32);
  EXPECT_GT(hues.size(), 20u);
}

TEST(Turtle, ObjAndGlbReadBackAsTheMeshThatWasMade) {
  const fs::path dir = test::scratchDir("turtle_files");
  const TurtleOptions o = coarse();
  const TurtleFiles files = writeTurtle(dir, o);
  const TexturedScan t = makeTurtle(o);  // deterministic: the same mesh again
  ASSERT_EQ(files.vertices, t.vertices.rows());
  for (const fs::path& path : {files.obj, files.glb}) {
    SCOPED_TRACE(path.string());
    const TriangleMesh m = loadMesh(path);
    EXPECT_EQ(m.faceCount(), t.faces.rows());
    EXPECT_EQ(int64_t(positions(m.vertices).size()), t.vertices.rows());  // split at texture seams, the same points
    ASSERT_TRUE(m.hasUv());
    const int material = m.face_material.size() ? m.face_material(0) : 0;
    ASSERT_LT(material, int(m.materials.size()));
    EXPECT_TRUE(!m.materials[material].texture_file.empty() || !m.materials[material].texture_bytes.empty());
    // Each face's corners carry the coordinates they were written with.
    int64_t checked = 0;
    for (int64_t f = 0; f < m.faceCount(); f += 97, ++checked)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d p = m.vertices.row(m.faces(f, k));
        const Eigen::Vector3d q = t.vertices.row(t.faces(f, k));
        ASSERT_LT((p - q).norm(), 1e-6) << "face " << f;
        ASSERT_LT((m.uv.row(m.faces(f, k)) - t.corner_uv.row(3 * f + k)).norm(), 1e-5f) << "face " << f << " corner " << k;
      }
    EXPECT_GT(checked, 50);
  }
  EXPECT_TRUE(fs::exists(dir / "turtle.mtl"));
  EXPECT_TRUE(fs::exists(dir / "turtle.jpg"));
  EXPECT_TRUE(fs::exists(files.parts));
}

}  // namespace
}  // namespace canomap
