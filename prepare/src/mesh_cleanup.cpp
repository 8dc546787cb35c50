#include "canomap/prepare/mesh_cleanup.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "canomap/core/error.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "steps.hpp"

namespace canomap {

double boundingBoxDiagonal(const Vertices& v) {
  if (v.rows() == 0) return 0;
  return (v.colwise().maxCoeff() - v.colwise().minCoeff()).norm();
}

WeldedMesh weldVertices(const TriangleMesh& mesh, double tolerance) {
  const int64_t n = mesh.vertexCount();
  WeldedMesh out;
  out.source_to_welded.assign(n, -1);
  std::vector<int64_t> representative;  // welded index -> first source vertex
  const double cell = tolerance > 0 ? tolerance : 1.0;
  auto cellOf = [&](int64_t i) {
    std::array<int64_t, 3> c;
    for (int k = 0; k < 3; ++k) c[k] = tolerance > 0 ? static_cast<int64_t>(std::floor(mesh.vertices(i, k) / cell)) : 0;
    return c;
  };
  struct Hash {
    size_t operator()(const std::array<int64_t, 3>& c) const {
      // unsigned: the products wrap instead of overflowing
      return std::hash<uint64_t>()(uint64_t(c[0]) * 73856093u ^ uint64_t(c[1]) * 19349663u ^ uint64_t(c[2]) * 83492791u);
    }
  };
  std::unordered_map<std::array<int64_t, 3>, std::vector<int32_t>, Hash> grid;
  std::unordered_map<std::array<int64_t, 3>, int32_t, Hash> exact;  // tolerance 0: bit-identical positions
  grid.reserve(static_cast<size_t>(n));
  const double tol2 = tolerance * tolerance;
  for (int64_t i = 0; i < n; ++i) {
    int32_t found = -1;
    if (tolerance > 0) {
      const auto c = cellOf(i);
      for (int dx = -1; dx <= 1 && found < 0; ++dx)
        for (int dy = -1; dy <= 1 && found < 0; ++dy)
          for (int dz = -1; dz <= 1 && found < 0; ++dz) {
            auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
            if (it == grid.end()) continue;
            for (int32_t w : it->second)
              if ((mesh.vertices.row(representative[w]) - mesh.vertices.row(i)).squaredNorm() <= tol2) {
                found = w;
                break;
              }
          }
      if (found < 0) {
        found = static_cast<int32_t>(representative.size());
        representative.push_back(i);
        grid[c].push_back(found);
      }
    } else {
      std::array<int64_t, 3> key;
      for (int k = 0; k < 3; ++k) std::memcpy(&key[k], &mesh.vertices(i, k), sizeof(double));
      auto [it, inserted] = exact.emplace(key, static_cast<int32_t>(representative.size()));
      if (inserted) representative.push_back(i);
      found = it->second;
    }
    out.source_to_welded[i] = found;
  }
  out.mesh.vertices.resize(static_cast<int64_t>(representative.size()), 3);
  for (size_t w = 0; w < representative.size(); ++w) out.mesh.vertices.row(static_cast<int64_t>(w)) = mesh.vertices.row(representative[w]);
  out.mesh.faces.resize(mesh.faceCount(), 3);
  for (int64_t f = 0; f < mesh.faceCount(); ++f)
    for (int c = 0; c < 3; ++c) out.mesh.faces(f, c) = out.source_to_welded[mesh.faces(f, c)];
  return out;
}

CleanupReport cleanScan(TriangleMesh& mesh, double relative_weld_tolerance) {
  CleanupReport report;
  report.input_vertices = mesh.vertexCount();
  report.input_faces = mesh.faceCount();
  const double diagonal = boundingBoxDiagonal(mesh.vertices);
  const double tolerance = relative_weld_tolerance * diagonal;
  const WeldedMesh welded = weldVertices(mesh, tolerance);
  const double min_double_area = std::pow(1e-12 * diagonal, 2);

  std::vector<bool> keep(mesh.faceCount(), true);
  struct TripleHash {
    size_t operator()(const std::array<int32_t, 3>& t) const {
      return std::hash<uint64_t>()((uint64_t(uint32_t(t[0])) * 2654435761u) ^ (uint64_t(uint32_t(t[1])) * 40503u) ^ uint32_t(t[2]));
    }
  };
  std::unordered_set<std::array<int32_t, 3>, TripleHash> seen;
  seen.reserve(static_cast<size_t>(mesh.faceCount()));
  for (int64_t f = 0; f < mesh.faceCount(); ++f) {
    std::array<int32_t, 3> w = {welded.mesh.faces(f, 0), welded.mesh.faces(f, 1), welded.mesh.faces(f, 2)};
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2] || (b - a).cross(c - a).squaredNorm() <= min_double_area) {
      keep[f] = false;
      ++report.degenerate_faces;
      continue;
    }
    std::sort(w.begin(), w.end());
    if (!seen.insert(w).second) {
      keep[f] = false;
      ++report.duplicate_faces;
    }
  }
  keepFaces(mesh, keep);

  std::vector<int32_t> new_index(mesh.vertexCount(), -1);
  for (int64_t f = 0; f < mesh.faceCount(); ++f)
    for (int c = 0; c < 3; ++c) new_index[mesh.faces(f, c)] = 0;
  int64_t kept = 0;
  for (auto& x : new_index)
    if (x == 0) x = static_cast<int32_t>(kept++);
  report.unreferenced_vertices = mesh.vertexCount() - kept;
  keepVertices(mesh, new_index, kept);

  std::vector<int32_t> remaining_weld(kept);
  for (int64_t i = 0; i < static_cast<int64_t>(new_index.size()); ++i)
    if (new_index[i] >= 0) remaining_weld[new_index[i]] = welded.source_to_welded[i];
  std::sort(remaining_weld.begin(), remaining_weld.end());
  report.welded_vertices = kept - (std::unique(remaining_weld.begin(), remaining_weld.end()) - remaining_weld.begin());
  return report;
}

TopologyReport analyzeTopology(int64_t vertex_count, const Faces& faces) {
  TopologyReport r;
  r.vertices = vertex_count;
  r.faces = faces.rows();
  std::unordered_map<uint64_t, int> edge_faces;
  edge_faces.reserve(static_cast<size_t>(3 * faces.rows()));
  for (int64_t f = 0; f < faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      uint32_t a = faces(f, c), b = faces(f, (c + 1) % 3);
      if (a > b) std::swap(a, b);
      ++edge_faces[(uint64_t(a) << 32) | b];
    }
  r.edges = static_cast<int64_t>(edge_faces.size());
  std::vector<int64_t> parent(vertex_count);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int64_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::unordered_set<int64_t> boundary_vertices;
  for (const auto& [key, count] : edge_faces) {
    if (count == 1) {
      ++r.boundary_edges;
      const int64_t a = static_cast<int64_t>(key >> 32), b = static_cast<int64_t>(key & 0xffffffffu);
      boundary_vertices.insert(a);
      boundary_vertices.insert(b);
      const int64_t ra = find(a), rb = find(b);
      if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    } else if (count > 2) {
      ++r.non_manifold_edges;
    }
  }
  std::unordered_set<int64_t> loops;
  for (int64_t v : boundary_vertices) loops.insert(find(v));
  r.boundary_loops = static_cast<int64_t>(loops.size());
  r.components = connectedComponents(vertex_count, faces).count;
  r.euler_characteristic = r.vertices - r.edges + r.faces;
  return r;
}

namespace detail {

CleanScan cleanAndWeld(TriangleMesh loaded, double relative_weld_tolerance, const std::filesystem::path& scan) {
  CleanScan out;
  out.render = std::move(loaded);
  out.cleanup = cleanScan(out.render, relative_weld_tolerance);
  if (out.render.faceCount() == 0) throw InputError(scan, "faces", "no valid triangle left after removing degenerate faces");
  out.diagonal = boundingBoxDiagonal(out.render.vertices);
  out.welded = weldVertices(out.render, relative_weld_tolerance * out.diagonal);
  return out;
}

}  // namespace detail

}  // namespace canomap
