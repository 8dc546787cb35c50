// Heat-method geodesics on any mesh against CGAL's exact shortest paths (a reference we did not
// write). Usage: geodesic_accuracy MESH [SOURCES=10] [TIME_FACTOR=1]
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>

#include <algorithm>
#include <cstdio>
#include <random>

#include "canomap/prepare/geodesics.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/core/mesh_io.hpp"

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using ShortestPath = CGAL::Surface_mesh_shortest_path<CGAL::Surface_mesh_shortest_path_traits<Kernel, SurfaceMesh>>;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s MESH [SOURCES] [TIME_FACTOR]\n", argv[0]);
    return 2;
  }
  canomap::TriangleMesh scan = canomap::loadMesh(argv[1]);
  canomap::cleanScan(scan, 1e-6);
  const canomap::WeldedMesh welded = canomap::weldVertices(scan, 1e-6 * canomap::boundingBoxDiagonal(scan.vertices));
  const canomap::TriangleMesh& m = welded.mesh;
  const int nsources = argc > 2 ? std::atoi(argv[2]) : 10;
  canomap::HeatGeodesicOptions heat;
  if (argc > 3) heat.time_factor = std::atof(argv[3]);

  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> v;
  for (Eigen::Index i = 0; i < m.vertexCount(); ++i) v.push_back(sm.add_vertex({m.vertices(i, 0), m.vertices(i, 1), m.vertices(i, 2)}));
  for (Eigen::Index f = 0; f < m.faceCount(); ++f)
    if (sm.add_face(v[m.faces(f, 0)], v[m.faces(f, 1)], v[m.faces(f, 2)]) == SurfaceMesh::null_face()) {
      std::fprintf(stderr, "CGAL cannot take this mesh (non-manifold)\n");
      return 1;
    }
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(m.vertexCount()) - 1);
  std::vector<int> sources(nsources);
  for (int& s : sources) s = pick(rng);
  for (bool delaunay : {true, false}) {
    canomap::LaplacianOptions lo;
    lo.intrinsic_delaunay = delaunay;
    const canomap::Laplacian lap = canomap::buildLaplacian(m.vertices, m.faces, lo);
    const Eigen::MatrixXd d = canomap::HeatGeodesicSolver(lap, heat).distances(sources);
    std::vector<double> rel;
    for (int j = 0; j < nsources; ++j) {
      ShortestPath sp(sm);
      sp.add_source_point(SurfaceMesh::Vertex_index(sources[j]));
      for (auto vd : sm.vertices()) {
        const double exact = sp.shortest_distance_to_source_points(vd).first;
        if (exact > 0) rel.push_back(std::abs(d(vd.idx(), j) - exact) / exact);
      }
    }
    std::sort(rel.begin(), rel.end());
    double mean = 0;
    for (double r : rel) mean += r;
    mean /= rel.size();
    std::printf("%-22s %lld vertices, %d sources: mean relative error %.3f%%, median %.3f%%, p95 %.3f%%, max %.1f%%\n",
                delaunay ? "intrinsic Delaunay" : "plain cotan", (long long)m.vertexCount(), nsources, 100 * mean,
                100 * rel[rel.size() / 2], 100 * rel[static_cast<size_t>(0.95 * rel.size())], 100 * rel.back());
  }
  return 0;
}
