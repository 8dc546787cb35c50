#include "canomap/core/mesh.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/convex_hull_3.h>

#include <algorithm>
#include <cmath>

namespace canomap {

void keepVertices(TriangleMesh& mesh, const std::vector<int32_t>& new_index, int64_t kept_count) {
  const int64_t n = mesh.vertexCount();
  Vertices v(kept_count, 3);
  TexCoords uv(mesh.hasUv() ? kept_count : 0, 2);
  Colors colors(mesh.hasColors() ? kept_count : 0, 4);
  for (int64_t i = 0; i < n; ++i) {
    const int32_t j = new_index[i];
    if (j < 0) continue;
    v.row(j) = mesh.vertices.row(i);
    if (mesh.hasUv()) uv.row(j) = mesh.uv.row(i);
    if (mesh.hasColors()) colors.row(j) = mesh.colors.row(i);
  }
  for (int64_t f = 0; f < mesh.faceCount(); ++f)
    for (int c = 0; c < 3; ++c) mesh.faces(f, c) = new_index[mesh.faces(f, c)];
  mesh.vertices = std::move(v);
  mesh.uv = std::move(uv);
  mesh.colors = std::move(colors);
}

void keepFaces(TriangleMesh& mesh, const std::vector<bool>& keep) {
  const int64_t kept = std::count(keep.begin(), keep.end(), true);
  Faces f(kept, 3);
  Eigen::VectorXi material(mesh.face_material.size() ? kept : 0);
  int64_t j = 0;
  for (int64_t i = 0; i < mesh.faceCount(); ++i) {
    if (!keep[i]) continue;
    f.row(j) = mesh.faces.row(i);
    if (material.size()) material[j] = mesh.face_material[i];
    ++j;
  }
  mesh.faces = std::move(f);
  mesh.face_material = std::move(material);
}

double surfaceArea(const Vertices& v, const Faces& f) {
  double area = 0;
  for (int64_t i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double vertexDiameter(const Vertices& v) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  std::vector<K::Point_3> points;
  points.reserve(v.rows());
  for (int64_t i = 0; i < v.rows(); ++i) points.emplace_back(v(i, 0), v(i, 1), v(i, 2));
  std::vector<Eigen::Vector3d> hull;
  if (points.size() >= 4) {
    std::vector<K::Point_3> extreme;
    CGAL::extreme_points_3(points, std::back_inserter(extreme));
    for (const auto& p : extreme) hull.emplace_back(p.x(), p.y(), p.z());
  }
  if (hull.size() < 2)  // degenerate (flat or tiny) input: use all points
    for (int64_t i = 0; i < v.rows(); ++i) hull.push_back(v.row(i).transpose());
  double best = 0;
  for (size_t i = 0; i < hull.size(); ++i)
    for (size_t j = i + 1; j < hull.size(); ++j) best = std::max(best, (hull[i] - hull[j]).squaredNorm());
  return std::sqrt(best);
}

std::vector<Eigen::Index> farthestPoints(const Vertices& points, int count, Eigen::Index first) {
  std::vector<Eigen::Index> taken;
  std::vector<double> d2(size_t(points.rows()), INFINITY);
  Eigen::Index next = first;
  while (int(taken.size()) < count && Eigen::Index(taken.size()) < points.rows()) {
    taken.push_back(next);
    Eigen::Index far = 0;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      d2[size_t(i)] = std::min(d2[size_t(i)], (points.row(i) - points.row(next)).squaredNorm());
      if (d2[size_t(i)] > d2[size_t(far)]) far = i;
    }
    next = far;
  }
  return taken;
}

}  // namespace canomap
