// Turning a scan into a clean render mesh and a welded canonical mesh.
// Scans split vertices at UV seams; canonical vertex identity must be topological, so vertices
// at the same position are welded. Degenerate and duplicate faces and unreferenced vertices go.
#pragma once

#include <cstdint>
#include <vector>

#include "canomap/core/mesh.hpp"

namespace canomap {

struct TopologyReport {
  int64_t vertices = 0, faces = 0, edges = 0;
  int components = 0;
  int64_t boundary_edges = 0;      // edges with one face
  int64_t boundary_loops = 0;      // connected chains of boundary edges
  int64_t non_manifold_edges = 0;  // edges with three or more faces
  int64_t euler_characteristic = 0;
};
TopologyReport analyzeTopology(int64_t vertex_count, const Faces& faces);

struct CleanupReport {
  int64_t input_vertices = 0, input_faces = 0;
  int64_t degenerate_faces = 0;      // repeated corners after welding, or zero area
  int64_t duplicate_faces = 0;       // same three (welded) vertices as an earlier face
  int64_t unreferenced_vertices = 0;
  int64_t welded_vertices = 0;       // render vertices merged into another one
};

struct WeldedMesh {
  TriangleMesh mesh;                   // positions and faces only
  std::vector<int32_t> source_to_welded;  // per input vertex
};

// Welds vertices closer than `tolerance` (absolute, same units as the mesh).
WeldedMesh weldVertices(const TriangleMesh& mesh, double tolerance);

// Cleans `mesh` in place (keeps its UV seams and attributes) and returns what it removed.
// `relative_weld_tolerance` is relative to the bounding-box diagonal.
CleanupReport cleanScan(TriangleMesh& mesh, double relative_weld_tolerance);

double boundingBoxDiagonal(const Vertices& v);

// CGAL's 3D alpha wrapping of the triangles (any soup: several pieces, intersecting, open or
// non-manifold): a watertight, 2-manifold, self-intersection-free surface about `offset` outside
// the input, which no ball of radius `alpha` can cross. Honours SIGINT/SIGTERM.
TriangleMesh alphaWrap(const Vertices& v, const Faces& f, double alpha, double offset);

}  // namespace canomap
