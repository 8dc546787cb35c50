// Internal steps of `prepare` that have no public header of their own.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <vector>

#include "canomap/prepare/mesh_cleanup.hpp"
#include "canomap/prepare/prepare.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap::detail {

// x_canonical = scale * rotation * (x - center)
struct CanonicalFrame {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d axis_variances = Eigen::Vector3d::Zero();  // PCA: surface variance per axis (scan units^2)
  Eigen::Matrix4d matrix() const;
  void apply(Vertices& v) const;
};

// PCA: centre at the area-weighted centroid, axes by decreasing surface variance (largest = x),
// x and y signs chosen so that the surface's third moment along them is positive, z = x cross y.
CanonicalFrame computeFrame(const Vertices& v, const Faces& f, FrameMode mode);
Eigen::Vector3d areaCentroid(const Vertices& v, const Faces& f);

// Edge-collapse simplification (Garland-Heckbert quadrics, CGAL) to at most target vertices.
// The input may be non-manifold: CGAL's polygon-soup repair makes it a valid surface first.
TriangleMesh simplifyMesh(const Vertices& v, const Faces& f, int64_t target_vertices);

// A loaded scan cleaned (cleanScan) and welded at `relative_weld_tolerance` of its bounding-box
// diagonal: the first step of prepare, and of the tools that look at meshes as prepare does.
// InputError naming `scan` when no triangle is left.
struct CleanScan {
  TriangleMesh render;  // cleaned, with its UV seams and attributes
  CleanupReport cleanup;
  WeldedMesh welded;
  double diagonal = 0;  // of the render mesh's bounding box
};
CleanScan cleanAndWeld(TriangleMesh loaded, double relative_weld_tolerance, const std::filesystem::path& scan);

// Components whose area is under `min_area_fraction` of the largest one's are dropped.
struct ComponentFilter {
  TriangleMesh mesh;                  // positions and faces of the components kept
  int kept = 0, dropped = 0;
  double dropped_area_fraction = 0;   // of the whole surface
};
ComponentFilter dropSmallComponents(const TriangleMesh& mesh, double min_area_fraction);

// The surface the canonical vertices live on, from the welded scan (canonical frame, metres):
// floaters dropped, CGAL's alpha wrap when the options and the topology ask for it (its alpha
// grown until the pieces join), simplified to the vertex budget.
struct CanonicalSurface {
  TriangleMesh mesh;  // positions and faces
  bool wrapped = false, simplified = false;
  std::string wrap_reason;  // why the surface is a wrap
  int pieces = 0;  // after dropping floaters
  int floaters_dropped = 0;
  double floater_area_fraction = 0;
  double wrap_alpha_m = 0, wrap_offset_m = 0, wrap_seconds = 0;
  int64_t wrap_vertices = 0;  // before simplification
  int stray_wraps_dropped = 0;
  int wrap_alpha_doublings = 0;  // alpha grew from the option's value until the pieces joined
};
CanonicalSurface canonicalSurface(const TriangleMesh& welded, const TopologyReport& topology, double diagonal_m,
                                  const PrepareOptions& options, const std::filesystem::path& scan);

// For each query point: the corner nearest to its closest point on the mesh surface.
std::vector<int32_t> closestSurfaceVertex(const Vertices& mesh_vertices, const Faces& mesh_faces, const Vertices& queries);

// preview.png: three views of the mesh (from +z, -y and +x of its frame), coloured by `scalar`.
void writePreview(const std::filesystem::path& path, const Vertices& v, const Faces& f, const Eigen::VectorXd& scalar);

}  // namespace canomap::detail
