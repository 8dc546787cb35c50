// One connected surface for models made of several meshes: CGAL's 3D alpha wrapping, and the
// component bookkeeping around it (floaters dropped before, stray wrap pieces after).
#include <CGAL/alpha_wrap_3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "canomap/core/error.hpp"
#include "canomap/core/progress.hpp"
#include "canomap/prepare/laplacian.hpp"
#include "cgal_mesh.hpp"
#include "steps.hpp"

namespace canomap::detail {

namespace {
// CGAL's wrapper has no interrupt of its own: its visitor is called before every facet it treats
// (thousands per second), so SIGINT/SIGTERM stop the wrap there.
struct InterruptibleVisitor : CGAL::Alpha_wraps_3::internal::Wrapping_default_visitor {
  int64_t facets = 0;
  template <typename Wrapper, typename Gate>
  void before_facet_treatment(const Wrapper&, const Gate&) {
    if (++facets % 4096 == 0) throwIfInterrupted();
  }
};

std::vector<double> componentAreas(const Vertices& v, const Faces& f, const Components& c) {
  std::vector<double> area(static_cast<size_t>(c.count), 0.0);
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), d = v.row(f(i, 2));
    area[static_cast<size_t>(c.label[f(i, 0)])] += 0.5 * (b - a).cross(d - a).norm();
  }
  return area;
}

// Positions and faces of the components `keep` says, and only their vertices.
TriangleMesh keepComponents(const TriangleMesh& mesh, const Components& c, const std::vector<bool>& keep) {
  TriangleMesh out;
  out.vertices = mesh.vertices;
  out.faces = mesh.faces;
  std::vector<bool> keep_face(static_cast<size_t>(mesh.faceCount()));
  for (Eigen::Index i = 0; i < mesh.faceCount(); ++i) keep_face[size_t(i)] = keep[size_t(c.label[mesh.faces(i, 0)])];
  keepFaces(out, keep_face);
  std::vector<int32_t> new_index(static_cast<size_t>(mesh.vertexCount()), -1);
  int32_t kept = 0;
  for (Eigen::Index i = 0; i < mesh.vertexCount(); ++i)
    if (keep[size_t(c.label[i])]) new_index[size_t(i)] = kept++;
  keepVertices(out, new_index, kept);
  return out;
}
}  // namespace

ComponentFilter dropSmallComponents(const TriangleMesh& mesh, double min_area_fraction) {
  const Components c = connectedComponents(mesh.vertexCount(), mesh.faces);
  const std::vector<double> area = componentAreas(mesh.vertices, mesh.faces, c);
  const double largest = area.empty() ? 0.0 : *std::max_element(area.begin(), area.end());
  ComponentFilter out;
  std::vector<bool> keep(area.size());
  double total = 0;
  for (size_t i = 0; i < area.size(); ++i) {
    keep[i] = area[i] >= min_area_fraction * largest;
    total += area[i];
    if (!keep[i]) {
      ++out.dropped;
      out.dropped_area_fraction += area[i];
    }
  }
  if (total > 0) out.dropped_area_fraction /= total;
  out.kept = c.count - out.dropped;
  out.mesh = out.dropped > 0 ? keepComponents(mesh, c, keep) : mesh;
  return out;
}

CanonicalSurface canonicalSurface(const TriangleMesh& welded, const TopologyReport& topology, double diagonal_m,
                                  const PrepareOptions& options, const std::filesystem::path& scan) {
  CanonicalSurface out;
  ComponentFilter pieces = dropSmallComponents(welded, options.min_component_area);
  out.pieces = pieces.kept;
  out.floaters_dropped = pieces.dropped;
  out.floater_area_fraction = pieces.dropped_area_fraction;
  out.wrapped = options.wrap == WrapMode::Always ||
                (options.wrap == WrapMode::Auto && (pieces.kept > 1 || topology.non_manifold_edges > 0));
  TriangleMesh surface;
  if (out.wrapped) {
    const auto start = std::chrono::steady_clock::now();
    // alpha sets the wrap's resolution too (its triangles are about alpha across): by default
    // the wrap gets about --vertices vertices (N = 0.7 area / alpha^2 on libcgal-demo's diplodocus
    // at alpha from 0.35% to 1% of its diagonal), at most 1% of the diagonal.
    const double area = surfaceArea(pieces.mesh.vertices, pieces.mesh.faces);
    out.wrap_alpha_m = options.wrap_alpha > 0
                           ? options.wrap_alpha * diagonal_m
                           : std::min(0.01 * diagonal_m, std::sqrt(0.7 * area / double(options.max_canonical_vertices)));
    out.wrap_offset_m = options.wrap_offset * diagonal_m;
    // Pieces farther apart than about alpha get wraps of their own (two unlinked knots, a hat
    // above a head): alpha doubles until one wrap holds them all, bridging the gaps; wraps of
    // under 1% of the main one's area are dropped instead.
    ComponentFilter wraps;
    for (;;) {
      surface = alphaWrap(pieces.mesh.vertices, pieces.mesh.faces, out.wrap_alpha_m, out.wrap_offset_m);
      wraps = dropSmallComponents(surface, 0.01);
      if (wraps.kept == 1) break;
      if (out.wrap_alpha_m >= 0.5 * diagonal_m)
        throw InputError(scan, "--wrap-alpha", "the model's pieces stay " + std::to_string(wraps.kept) +
                                                   " separate wraps even at alpha = half its diagonal");
      out.wrap_alpha_m = std::min(2 * out.wrap_alpha_m, 0.5 * diagonal_m);
      ++out.wrap_alpha_doublings;
    }
    surface = std::move(wraps.mesh);
    out.stray_wraps_dropped = wraps.dropped;
    out.wrap_vertices = surface.vertexCount();
    out.wrap_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  } else {
    surface = std::move(pieces.mesh);
  }
  out.simplified = surface.vertexCount() > options.max_canonical_vertices;
  out.mesh = out.simplified ? simplifyMesh(surface.vertices, surface.faces, options.max_canonical_vertices) : std::move(surface);
  // Pieces joined only at single vertices (Blender's Suzanne: eyes touching the head at a
  // point) count as one component above, but simplification splits such vertices apart.
  if (!out.wrapped && options.wrap == WrapMode::Auto && connectedComponents(out.mesh.vertexCount(), out.mesh.faces).count > 1) {
    PrepareOptions wrap_it = options;
    wrap_it.wrap = WrapMode::Always;
    CanonicalSurface wrapped = canonicalSurface(welded, topology, diagonal_m, wrap_it, scan);
    wrapped.wrap_reason = "pieces that meet only at single vertices";
    return wrapped;
  }
  if (out.wrapped)
    out.wrap_reason = options.wrap == WrapMode::Always ? "--wrap always"
                      : pieces.kept > 1                ? std::to_string(pieces.kept) + " pieces"
                                                       : "non-manifold edges";
  return out;
}

}  // namespace canomap::detail

namespace canomap {

TriangleMesh alphaWrap(const Vertices& v, const Faces& f, double alpha, double offset) {
  using namespace detail;
  const CgalSoup soup = toCgalSoup(v, f);
  CgalSurfaceMesh wrap;
  InterruptibleVisitor visitor;
  CGAL::alpha_wrap_3(soup.points, soup.triangles, alpha, offset, wrap, CGAL::parameters::default_values(),
                     CGAL::parameters::visitor(std::ref(visitor)));
  if (wrap.number_of_faces() == 0) throw Error("alpha wrapping produced no surface");
  wrap.collect_garbage();
  return fromCgalSurfaceMesh(wrap, "alpha wrapping");
}

}  // namespace canomap
