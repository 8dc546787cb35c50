#include <gtest/gtest.h>

#include "canomap/prepare/mesh_cleanup.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

// A unit cube whose six faces each have their own four vertices (as a UV-mapped scan would).
TriangleMesh splitCube() {
  TriangleMesh m;
  m.vertices.resize(24, 3);
  m.faces.resize(12, 3);
  m.uv.resize(24, 2);
  int v = 0, f = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, w = (axis + 2) % 3;
      const int base = v;
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3d p;
        p[axis] = side;
        p[u] = (k == 1 || k == 2) ? 1 : 0;
        p[w] = (k >= 2) ? 1 : 0;
        m.vertices.row(v) = p;
        m.uv.row(v++) << float(k % 2), float(k / 2);
      }
      if (side) m.faces.row(f++) << base, base + 1, base + 2, m.faces.row(f++) << base, base + 2, base + 3;
      else m.faces.row(f++) << base, base + 2, base + 1, m.faces.row(f++) << base, base + 3, base + 2;
    }
  return m;
}

TEST(Weld, MergesSeamVerticesIntoTopologicalOnes) {
  const TriangleMesh cube = splitCube();
  const WeldedMesh w = weldVertices(cube, 1e-9);
  EXPECT_EQ(w.mesh.vertexCount(), 8);
  EXPECT_EQ(w.mesh.faceCount(), 12);
  const TopologyReport t = analyzeTopology(w.mesh.vertexCount(), w.mesh.faces);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.boundary_edges, 0);
  EXPECT_EQ(t.non_manifold_edges, 0);
  EXPECT_EQ(t.euler_characteristic, 2);
  // Before welding, the cube is six separate squares.
  const TopologyReport split = analyzeTopology(cube.vertexCount(), cube.faces);
  EXPECT_EQ(split.components, 6);
  EXPECT_EQ(split.boundary_loops, 6);
}

TEST(Cleanup, DropsDegenerateDuplicateFacesAndUnreferencedVertices) {
  TriangleMesh m = splitCube();
  const Eigen::Index n = m.vertexCount();
  m.vertices.conservativeResize(n + 2, 3);
  m.vertices.row(n) << 5, 5, 5;       // unreferenced
  m.vertices.row(n + 1) = 0.5 * (m.vertices.row(0) + m.vertices.row(1));  // on the edge 0-1
  m.uv.conservativeResize(n + 2, 2);
  m.uv.bottomRows(2).setZero();
  m.faces.conservativeResize(m.faceCount() + 3, 3);
  m.faces.row(12) = m.faces.row(0);                   // duplicate
  m.faces.row(13) << 0, 0, 1;                         // repeated corner
  m.faces.row(14) << 0, static_cast<int>(n + 1), 1;   // collinear: zero area
  const CleanupReport r = cleanScan(m, 1e-9);
  EXPECT_EQ(r.duplicate_faces, 1);
  EXPECT_EQ(r.degenerate_faces, 2);
  EXPECT_EQ(r.unreferenced_vertices, 2);
  EXPECT_EQ(m.faceCount(), 12);
  EXPECT_EQ(m.vertexCount(), 24);
  EXPECT_EQ(m.uv.rows(), 24);  // attributes follow the vertices
  EXPECT_EQ(r.welded_vertices, 16);
}

TEST(Topology, ReportsBoundariesAndNonManifoldEdges) {
  TriangleMesh m;
  m.vertices.resize(5, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
  m.faces.resize(3, 3);
  m.faces << 0, 1, 2, 1, 0, 3, 0, 1, 4;  // three triangles on the edge 0-1
  const TopologyReport t = analyzeTopology(5, m.faces);
  EXPECT_EQ(t.non_manifold_edges, 1);
  EXPECT_EQ(t.boundary_edges, 6);
  EXPECT_EQ(t.components, 1);
}

}  // namespace
}  // namespace canomap
