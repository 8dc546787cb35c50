// Our meshes as CGAL's and back: the triangle soups and Surface_mesh that simplification, the
// alpha wrap and the tests' exact geodesics work on (EPICK kernel throughout).
#pragma once

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>

#include <array>
#include <vector>

#include "canomap/core/error.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap::detail {

using CgalKernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using CgalPoint = CgalKernel::Point_3;
using CgalSurfaceMesh = CGAL::Surface_mesh<CgalPoint>;

struct CgalSoup {
  std::vector<CgalPoint> points;
  std::vector<std::array<std::size_t, 3>> triangles;
};

inline CgalSoup toCgalSoup(const Vertices& v, const Faces& f) {
  CgalSoup soup;
  soup.points.reserve(static_cast<size_t>(v.rows()));
  for (Eigen::Index i = 0; i < v.rows(); ++i) soup.points.emplace_back(v(i, 0), v(i, 1), v(i, 2));
  soup.triangles.resize(static_cast<size_t>(f.rows()));
  for (Eigen::Index i = 0; i < f.rows(); ++i)
    soup.triangles[static_cast<size_t>(i)] = {std::size_t(f(i, 0)), std::size_t(f(i, 1)), std::size_t(f(i, 2))};
  return soup;
}

// A manifold triangle mesh as a Surface_mesh, vertex i as vertex index i.
inline CgalSurfaceMesh toCgalSurfaceMesh(const TriangleMesh& m) {
  CgalSurfaceMesh sm;
  std::vector<CgalSurfaceMesh::Vertex_index> v;
  v.reserve(static_cast<size_t>(m.vertexCount()));
  for (Eigen::Index i = 0; i < m.vertexCount(); ++i) v.push_back(sm.add_vertex({m.vertices(i, 0), m.vertices(i, 1), m.vertices(i, 2)}));
  for (Eigen::Index f = 0; f < m.faceCount(); ++f) sm.add_face(v[size_t(m.faces(f, 0))], v[size_t(m.faces(f, 1))], v[size_t(m.faces(f, 2))]);
  return sm;
}

// Positions and triangles of a Surface_mesh without garbage (collect_garbage first).
inline TriangleMesh fromCgalSurfaceMesh(const CgalSurfaceMesh& mesh, const char* what) {
  TriangleMesh out;
  out.vertices.resize(static_cast<Eigen::Index>(mesh.number_of_vertices()), 3);
  for (auto vd : mesh.vertices()) {
    const CgalPoint& p = mesh.point(vd);
    out.vertices.row(vd.idx()) << p.x(), p.y(), p.z();
  }
  out.faces.resize(static_cast<Eigen::Index>(mesh.number_of_faces()), 3);
  Eigen::Index row = 0;
  for (auto fd : mesh.faces()) {
    int c = 0;
    for (auto vd : CGAL::vertices_around_face(mesh.halfedge(fd), mesh)) {
      if (c < 3) out.faces(row, c) = static_cast<int32_t>(vd.idx());
      ++c;
    }
    if (c != 3) throw Error(std::string(what) + " produced a non-triangle face");
    ++row;
  }
  return out;
}

}  // namespace canomap::detail
