#include "canomap/prepare/laplacian.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace canomap {

namespace {

// Halfedge h = 3 f + c runs from corner c to corner c+1 of face f; it is opposite corner c+2.
inline int64_t nextHe(int64_t h) { return h - h % 3 + (h % 3 + 1) % 3; }
inline int64_t prevHe(int64_t h) { return h - h % 3 + (h % 3 + 2) % 3; }

double triangleArea(double a, double b, double c) {
  // Kahan's stable Heron formula (sorted a >= b >= c).
  if (a < b) std::swap(a, b);
  if (a < c) std::swap(a, c);
  if (b < c) std::swap(b, c);
  const double s = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
  return s > 0 ? 0.25 * std::sqrt(s) : 0.0;
}

// cot of the angle opposite edge a in a triangle with edges a, b, c.
double cotOpposite(double a, double b, double c) {
  const double area = triangleArea(a, b, c);
  if (area <= 0) return 0.0;
  return (b * b + c * c - a * a) / (4.0 * area);
}

struct IntrinsicTriangulation {
  std::vector<int32_t> vertex;  // per halfedge: its tail vertex
  std::vector<int64_t> twin;    // -1: boundary or non-manifold (never flipped)
  std::vector<double> length;

  double cotOppositeHe(int64_t h) const { return cotOpposite(length[h], length[nextHe(h)], length[prevHe(h)]); }

  bool isDelaunay(int64_t h) const {
    const int64_t t = twin[h];
    if (t < 0) return true;
    return cotOppositeHe(h) + cotOppositeHe(t) >= -1e-12;
  }

  // Flips the edge of h; returns false (and changes nothing) for configurations a flip cannot handle.
  bool flip(int64_t h) {
    const int64_t t = twin[h];
    const int64_t fa = h / 3, fb = t / 3;
    if (fa == fb) return false;
    const int64_t a1 = nextHe(h), a2 = prevHe(h), b1 = nextHe(t), b2 = prevHe(t);
    const int64_t outer[4] = {twin[a1], twin[a2], twin[b1], twin[b2]};
    for (int64_t o : outer)
      if (o >= 0 && (o / 3 == fa || o / 3 == fb)) return false;
    const int32_t i = vertex[h], j = vertex[a1], k = vertex[a2], l = vertex[b2];
    const double lij = length[h], ljk = length[a1], lki = length[a2], lil = length[b1], llj = length[b2];
    // Lay out both triangles in the plane: i at the origin, j on +x, k above, l below.
    const double kx = (lij * lij + lki * lki - ljk * ljk) / (2 * lij);
    const double ky = std::sqrt(std::max(0.0, lki * lki - kx * kx));
    const double lx = (lij * lij + lil * lil - llj * llj) / (2 * lij);
    const double ly = -std::sqrt(std::max(0.0, lil * lil - lx * lx));
    const double lkl = std::hypot(kx - lx, ky - ly);
    if (!(lkl > 0) || triangleArea(lki, lil, lkl) <= 0 || triangleArea(llj, ljk, lkl) <= 0) return false;
    // New faces: A = (k, i, l), B = (l, j, k).
    const int64_t A = 3 * fa, B = 3 * fb;
    vertex[A] = k, vertex[A + 1] = i, vertex[A + 2] = l;
    vertex[B] = l, vertex[B + 1] = j, vertex[B + 2] = k;
    length[A] = lki, length[A + 1] = lil, length[A + 2] = lkl;
    length[B] = llj, length[B + 1] = ljk, length[B + 2] = lkl;
    const int64_t new_twin[6] = {outer[1], outer[2], B + 2, outer[3], outer[0], A + 2};
    const int64_t slots[6] = {A, A + 1, A + 2, B, B + 1, B + 2};
    for (int s = 0; s < 6; ++s) {
      twin[slots[s]] = new_twin[s];
      if (new_twin[s] >= 0 && s != 2 && s != 5) twin[new_twin[s]] = slots[s];
    }
    return true;
  }
};

IntrinsicTriangulation makeTriangulation(const Vertices& v, const Faces& f) {
  IntrinsicTriangulation tri;
  const int64_t nh = 3 * f.rows();
  tri.vertex.resize(nh);
  tri.twin.assign(nh, -1);
  tri.length.resize(nh);
  for (int64_t face = 0; face < f.rows(); ++face)
    for (int c = 0; c < 3; ++c) {
      const int64_t h = 3 * face + c;
      tri.vertex[h] = f(face, c);
      tri.length[h] = (v.row(f(face, c)) - v.row(f(face, (c + 1) % 3))).norm();
    }
  // Pair halfedges i->j with j->i only where exactly one of each exists (manifold, consistently
  // oriented edges). Anything else stays unpaired: such edges are never flipped.
  std::unordered_map<uint64_t, std::pair<int64_t, int>> seen;  // directed edge -> (halfedge, count)
  seen.reserve(static_cast<size_t>(nh));
  auto key = [](uint32_t a, uint32_t b) { return (uint64_t(a) << 32) | b; };
  for (int64_t h = 0; h < nh; ++h) {
    auto& e = seen[key(tri.vertex[h], tri.vertex[nextHe(h)])];
    e.first = h;
    ++e.second;
  }
  for (int64_t h = 0; h < nh; ++h) {
    const uint32_t a = tri.vertex[h], b = tri.vertex[nextHe(h)];
    const auto& fwd = seen[key(a, b)];
    auto it = seen.find(key(b, a));
    if (it == seen.end() || fwd.second != 1 || it->second.second != 1) continue;
    tri.twin[h] = it->second.first;
  }
  return tri;
}

}  // namespace

Laplacian buildLaplacian(const Vertices& vertices, const Faces& faces, const LaplacianOptions& options) {
  IntrinsicTriangulation tri = makeTriangulation(vertices, faces);
  const int64_t nh = static_cast<int64_t>(tri.vertex.size());
  Laplacian out;
  out.mean_edge_length = nh ? std::accumulate(tri.length.begin(), tri.length.end(), 0.0) / nh : 0.0;

  if (options.intrinsic_delaunay) {
    std::vector<int64_t> stack;
    std::vector<uint8_t> queued(nh, 0);
    for (int64_t h = 0; h < nh; ++h)
      if (tri.twin[h] > h) stack.push_back(h), queued[h] = 1;
    const int64_t max_flips = 50 * nh + 1000;  // flips terminate; this only guards bad input
    while (!stack.empty() && out.flips < max_flips) {
      int64_t h = stack.back();
      stack.pop_back();
      queued[h] = 0;
      if (tri.twin[h] < 0 || tri.isDelaunay(h)) continue;
      const int64_t fa = h / 3, fb = tri.twin[h] / 3;
      if (!tri.flip(h)) continue;
      ++out.flips;
      for (int64_t g : {3 * fa, 3 * fa + 1, 3 * fb, 3 * fb + 1}) {  // the four outer edges
        const int64_t t = tri.twin[g];
        if (t < 0) continue;
        const int64_t rep = std::min(g, t);
        if (!queued[rep]) stack.push_back(rep), queued[rep] = 1;
      }
    }
  }

  const int64_t n = vertices.rows();
  out.faces.resize(faces.rows(), 3);
  out.edge_lengths.resize(faces.rows(), 3);
  out.mass = Eigen::VectorXd::Zero(n);
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(12 * faces.rows()));
  for (int64_t f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      out.faces(f, c) = tri.vertex[3 * f + c];
      out.edge_lengths(f, c) = tri.length[3 * f + c];
    }
    const double area = triangleArea(out.edge_lengths(f, 0), out.edge_lengths(f, 1), out.edge_lengths(f, 2));
    for (int c = 0; c < 3; ++c) out.mass[out.faces(f, c)] += area / 3.0;
    for (int c = 0; c < 3; ++c) {
      const int64_t h = 3 * f + c;
      const double w = 0.5 * tri.cotOppositeHe(h);
      const int u = out.faces(f, c), v = out.faces(f, (c + 1) % 3);
      if (u == v) continue;
      triplets.emplace_back(u, v, -w);
      triplets.emplace_back(v, u, -w);
      triplets.emplace_back(u, u, w);
      triplets.emplace_back(v, v, w);
    }
  }
  out.stiffness.resize(n, n);
  out.stiffness.setFromTriplets(triplets.begin(), triplets.end());
  out.stiffness.makeCompressed();
  return out;
}

Eigen::SparseMatrix<double> Laplacian::massMatrix() const {
  Eigen::SparseMatrix<double> m(mass.size(), mass.size());
  m.reserve(Eigen::VectorXi::Constant(mass.size(), 1));
  for (Eigen::Index i = 0; i < mass.size(); ++i) m.insert(i, i) = mass[i];
  m.makeCompressed();
  return m;
}

Components connectedComponents(int64_t vertex_count, const Faces& faces) {
  std::vector<int64_t> parent(vertex_count);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int64_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (int64_t f = 0; f < faces.rows(); ++f)
    for (int c = 1; c < 3; ++c) {
      const int64_t a = find(faces(f, 0)), b = find(faces(f, c));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  Components out;
  out.label.resize(vertex_count);
  std::vector<int> id(vertex_count, -1);
  for (int64_t v = 0; v < vertex_count; ++v) {
    const int64_t r = find(v);
    if (id[r] < 0) id[r] = out.count++;
    out.label[v] = id[r];
  }
  return out;
}

}  // namespace canomap
