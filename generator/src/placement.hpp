// Geometry the randomizer needs: clutter primitives, quasi-static resting poses, deformations.
#pragma once

#include <string>
#include <vector>

#include "canomap/core/frame_spec.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap::generator {

// Clutter primitives by name: box, cylinder, sphere, cone, torus.
bool isPrimitive(const std::string& name);
// A closed primitive mesh with unit diameter, centred at the origin: box, cylinder, sphere, cone, torus.
TriangleMesh primitiveMesh(const std::string& name);

// A stable way for a rigid body to rest on a plane: the convex-hull facet it stands on.
struct RestingPose {
  Eigen::Vector3d down;  // the facet's outward normal (object frame): it points at the table
  double probability;    // quasi-static: the solid angle of the facet seen from the centre of mass / 4 pi
};

// Centre of mass of the solid (signed-tetrahedron volumes; the area centroid for open meshes).
Eigen::Vector3d centreOfMass(const Vertices& v, const Faces& f);

// The stable resting facets of the convex hull of `v` about `com` (the facet contains the
// projection of the centre of mass), in an order fixed by their normals; probabilities sum to 1.
std::vector<RestingPose> restingPoses(const Vertices& v, const Eigen::Vector3d& com);

// Rotation that puts `down` along world -z, then a yaw about z.
Eigen::Matrix3d restingRotation(const Eigen::Vector3d& down, double yaw);

// Applies a deformation to rest vertices (object frame). Bends keep arc length along the normal.
Vertices deformVertices(const Vertices& rest, const DeformationSpec& d);

}  // namespace canomap::generator
