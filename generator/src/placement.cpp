#include "placement.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

#include <cmath>
#include <map>
#include <random>

#include "canomap/core/error.hpp"

namespace canomap::generator {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using HullMesh = CGAL::Surface_mesh<Kernel::Point_3>;

struct Builder {
  std::vector<Eigen::Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  int add(const Eigen::Vector3d& p) {
    v.push_back(p);
    return int(v.size()) - 1;
  }
  void tri(int a, int b, int c) { f.emplace_back(a, b, c); }
  void quad(int a, int b, int c, int d) { tri(a, b, c), tri(a, c, d); }
  TriangleMesh mesh() const {
    TriangleMesh m;
    m.vertices.resize(Eigen::Index(v.size()), 3);
    m.faces.resize(Eigen::Index(f.size()), 3);
    for (size_t i = 0; i < v.size(); ++i) m.vertices.row(Eigen::Index(i)) = v[i].transpose();
    for (size_t i = 0; i < f.size(); ++i) m.faces.row(Eigen::Index(i)) = f[i].transpose().cast<int32_t>();
    return m;
  }
};

// A surface of revolution around z from a profile of (radius, z) points, capped at both ends.
TriangleMesh revolve(const std::vector<std::pair<double, double>>& profile, int segments) {
  Builder b;
  std::vector<std::vector<int>> rings;
  for (const auto& [r, z] : profile) {
    std::vector<int> ring;
    if (r < 1e-12) {
      ring.assign(segments, b.add({0, 0, z}));
    } else {
      for (int s = 0; s < segments; ++s) {
        const double a = 2 * M_PI * s / segments;
        ring.push_back(b.add({r * std::cos(a), r * std::sin(a), z}));
      }
    }
    rings.push_back(ring);
  }
  for (size_t k = 0; k + 1 < rings.size(); ++k)
    for (int s = 0; s < segments; ++s) {
      const int s1 = (s + 1) % segments;
      const int a = rings[k][s], bb = rings[k][s1], c = rings[k + 1][s1], d = rings[k + 1][s];
      if (a != bb) b.tri(a, bb, c);
      if (c != d) b.tri(a, c, d);
    }
  // caps for rings that are not points
  auto cap = [&](const std::vector<int>& ring, double z, bool up) {
    if (ring[0] == ring[1]) return;
    const int centre = b.add({0, 0, z});
    for (int s = 0; s < segments; ++s) {
      const int s1 = (s + 1) % segments;
      up ? b.tri(centre, ring[s], ring[s1]) : b.tri(centre, ring[s1], ring[s]);
    }
  };
  cap(rings.front(), profile.front().second, false);
  cap(rings.back(), profile.back().second, true);
  return b.mesh();
}

void normalizeToUnitDiameter(TriangleMesh& m) {
  const Eigen::Vector3d centre = 0.5 * (m.vertices.colwise().minCoeff() + m.vertices.colwise().maxCoeff()).transpose();
  m.vertices.rowwise() -= centre.transpose();
  const double d = vertexDiameter(m.vertices);
  m.vertices /= d;
}

}  // namespace

bool isPrimitive(const std::string& name) {
  return name == "box" || name == "cylinder" || name == "sphere" || name == "cone" || name == "torus";
}

TriangleMesh primitiveMesh(const std::string& name) {
  TriangleMesh m;
  if (name == "box") {
    Builder b;
    // 0.6 x 0.4 x 0.3 box, subdivided so that bends and smooth deformations could act on it too.
    const Eigen::Vector3d h(0.3, 0.2, 0.15);
    int c[8];
    for (int i = 0; i < 8; ++i) c[i] = b.add({(i & 1 ? 1 : -1) * h.x(), (i & 2 ? 1 : -1) * h.y(), (i & 4 ? 1 : -1) * h.z()});
    b.quad(c[0], c[2], c[3], c[1]);  // -z
    b.quad(c[4], c[5], c[7], c[6]);  // +z
    b.quad(c[0], c[1], c[5], c[4]);  // -y
    b.quad(c[2], c[6], c[7], c[3]);  // +y
    b.quad(c[0], c[4], c[6], c[2]);  // -x
    b.quad(c[1], c[3], c[7], c[5]);  // +x
    m = b.mesh();
  } else if (name == "cylinder") {
    m = revolve({{0.3, -0.4}, {0.3, 0.4}}, 48);
  } else if (name == "cone") {
    m = revolve({{0.35, -0.3}, {0.0, 0.4}}, 48);
  } else if (name == "sphere") {
    std::vector<std::pair<double, double>> profile;
    for (int i = 0; i <= 24; ++i) {
      const double t = M_PI * i / 24;
      profile.emplace_back(0.5 * std::sin(t), -0.5 * std::cos(t));
    }
    m = revolve(profile, 48);
  } else if (name == "torus") {
    Builder b;
    const int nu = 48, nv = 24;
    const double R = 0.35, r = 0.12;
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nv; ++j) {
        const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
        b.add({(R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)});
      }
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nv; ++j) {
        const int i1 = (i + 1) % nu, j1 = (j + 1) % nv;
        b.quad(i * nv + j, i1 * nv + j, i1 * nv + j1, i * nv + j1);
      }
    m = b.mesh();
  } else {
    throw Error("unknown primitive " + name);
  }
  normalizeToUnitDiameter(m);
  return m;
}

Eigen::Vector3d centreOfMass(const Vertices& v, const Faces& f) {
  double volume = 0, area = 0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero(), area_moment = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    const double vol = a.dot(b.cross(c)) / 6.0;  // signed tetrahedron with the origin
    volume += vol;
    moment += vol * (a + b + c) / 4.0;
    const double ar = 0.5 * (b - a).cross(c - a).norm();
    area += ar;
    area_moment += ar * (a + b + c) / 3.0;
  }
  // An open or badly oriented mesh has no meaningful volume: fall back to the surface centroid.
  const double scale = std::pow(std::max(area, 1e-30), 1.5);
  if (volume > 1e-3 * scale) return moment / volume;
  return area > 0 ? Eigen::Vector3d(area_moment / area) : Eigen::Vector3d(v.colwise().mean().transpose());
}

namespace {
// Solid angle of triangle (a, b, c) seen from the origin (Van Oosterom & Strackee).
double solidAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return std::abs(2.0 * std::atan2(num, den));
}
}  // namespace

std::vector<RestingPose> restingPoses(const Vertices& v, const Eigen::Vector3d& com) {
  std::vector<Kernel::Point_3> points;
  points.reserve(size_t(v.rows()));
  for (Eigen::Index i = 0; i < v.rows(); ++i) points.emplace_back(v(i, 0), v(i, 1), v(i, 2));
  HullMesh hull;
  CGAL::convex_hull_3(points.begin(), points.end(), hull);
  if (hull.number_of_faces() < 4) throw Error("the mesh is flat: it has no convex hull to rest on");

  // Group hull triangles into facets by their (quantized) plane, then test each facet.
  struct Facet {
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> points;
    double solid_angle = 0;
    bool contains_com = false;
  };
  std::map<std::tuple<long, long, long, long>, Facet> facets;
  const double size = (v.colwise().maxCoeff() - v.colwise().minCoeff()).norm();
  for (auto f : hull.faces()) {
    std::vector<Eigen::Vector3d> p;
    for (auto vh : hull.vertices_around_face(hull.halfedge(f))) {
      const auto& q = hull.point(vh);
      p.emplace_back(q.x(), q.y(), q.z());
    }
    Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]);
    if (n.norm() < 1e-20) continue;
    n.normalize();
    const double offset = n.dot(p[0] - com);  // > 0: the plane is at this height below the COM
    const auto key = std::make_tuple(std::lround(n.x() * 200), std::lround(n.y() * 200), std::lround(n.z() * 200), std::lround(offset / size * 200));
    Facet& facet = facets[key];
    facet.normal += n * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    facet.points.insert(facet.points.end(), p.begin(), p.end());
    facet.solid_angle += solidAngle(p[0] - com, p[1] - com, p[2] - com);
    // Does the COM's projection along n land in this triangle?
    const Eigen::Vector3d q = com + n * offset;
    const double w0 = n.dot((p[1] - q).cross(p[2] - q)), w1 = n.dot((p[2] - q).cross(p[0] - q)), w2 = n.dot((p[0] - q).cross(p[1] - q));
    if (w0 >= 0 && w1 >= 0 && w2 >= 0) facet.contains_com = true;
  }
  std::vector<RestingPose> poses;
  double total = 0;
  // CGAL may triangulate a planar facet differently from run to run (its choice depends on memory
  // addresses), which changes a summed normal in the last bits: take the plane through three
  // extreme points of the facet's vertex set instead, chosen from the set alone.
  auto lexLess = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3); };
  auto facetNormal = [&](Facet f) {
    std::sort(f.points.begin(), f.points.end(), lexLess);
    const Eigen::Vector3d a = f.points.front();
    Eigen::Vector3d b = a, c = a;
    for (const auto& q : f.points)
      if ((q - a).squaredNorm() > (b - a).squaredNorm()) b = q;
    for (const auto& q : f.points)
      if ((q - a).cross(b - a).squaredNorm() > (c - a).cross(b - a).squaredNorm()) c = q;
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-30) return Eigen::Vector3d(f.normal.normalized());
    n.normalize();
    return Eigen::Vector3d(n.dot(f.normal) < 0 ? -n : n);
  };
  for (const auto& [key, f] : facets)
    if (f.contains_com) {
      poses.push_back({facetNormal(f), f.solid_angle});
      total += f.solid_angle;
    }
  if (poses.empty() || total <= 0) throw Error("no stable resting pose found on the convex hull");
  for (auto& p : poses) p.probability /= total;
  return poses;
}

Eigen::Matrix3d restingRotation(const Eigen::Vector3d& down, double yaw) {
  const Eigen::Matrix3d to_table = Eigen::Quaterniond::FromTwoVectors(down, -Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * to_table;
}

Vertices deformVertices(const Vertices& rest, const DeformationSpec& d) {
  if (d.kind == "none") return rest;
  Vertices out = rest;
  if (d.kind == "bend") {
    // Frame: n across the bend plane, m the side it bends toward, the hinge along n x m.
    const Eigen::Vector3d n = d.normal.normalized();
    const Eigen::Vector3d m = (d.toward - d.toward.dot(n) * n).normalized();
    const double R = d.radius, L = d.angle * R;
    const Eigen::Vector3d centre = d.origin + R * m;
    for (Eigen::Index i = 0; i < rest.rows(); ++i) {
      const Eigen::Vector3d p = rest.row(i).transpose();
      const double s = n.dot(p - d.origin), h = m.dot(p - d.origin);
      if (s <= 0) continue;
      const Eigen::Vector3d lateral = p - d.origin - s * n - h * m;  // along the hinge: unchanged
      const double phi = std::min(s, L) / R;
      Eigen::Vector3d q = centre + (R - h) * (-std::cos(phi) * m + std::sin(phi) * n) + lateral;
      if (s > L) q += (s - L) * (std::cos(d.angle) * n + std::sin(d.angle) * m);
      out.row(i) = q.transpose();
    }
  } else if (d.kind == "smooth") {
    std::mt19937_64 rng(d.seed);
    auto uniform = [&] { return double(rng() >> 11) * 0x1.0p-53; };
    auto gaussian3 = [&] {
      Eigen::Vector3d g;
      for (int k = 0; k < 3; ++k) g[k] = std::sqrt(-2 * std::log(1 - uniform())) * std::cos(2 * M_PI * uniform());
      return g;
    };
    const double k = 2 * M_PI / d.wavelength;
    const double per_wave = d.amplitude / std::sqrt(std::max(1, d.waves));
    for (int w = 0; w < d.waves; ++w) {
      const Eigen::Vector3d dir = gaussian3().normalized() * k, disp = gaussian3().normalized() * per_wave;
      const double phase = 2 * M_PI * uniform();
      for (Eigen::Index i = 0; i < rest.rows(); ++i) out.row(i) += (disp * std::sin(dir.dot(rest.row(i).transpose()) + phase)).transpose();
    }
  } else {
    throw Error("unknown deformation " + d.kind);
  }
  return out;
}

}  // namespace canomap::generator
