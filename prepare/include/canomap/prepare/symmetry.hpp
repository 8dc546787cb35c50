// Extrinsic mirror symmetry of a mesh across a plane of its canonical frame: the mirror vertex
// of every vertex (nearest neighbour of its reflection), made an involution.
#pragma once

#include <Eigen/Core>
#include <string>

#include "canomap/core/mesh.hpp"

namespace canomap {

struct SymmetryOptions {
  // Mirror plane through `center` normal to this axis of the frame: 0 = x, 1 = y, 2 = z, or
  // -1 to try all three and keep the best match.
  int axis = -1;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  int candidates = 8;      // nearest neighbours considered when pairing vertices
  int pairing_rounds = 8;  // rounds that pair the vertices left unpaired by the previous round
};

struct SymmetryMap {
  Eigen::VectorXi mirror;            // mirror[i] = j and mirror[j] = i; i for vertices on the plane
  int axis = 0;
  double mean_residual = 0;          // mean |reflect(v_i) - v_mirror[i]|, m
  double residual_over_diameter = 0;
  double fixed_fraction = 0;         // vertices mapped to themselves
  Eigen::Vector3d axis_residuals{0, 0, 0};  // mean nearest-neighbour residual per axis (m)
};

SymmetryMap findMirrorSymmetry(const Vertices& vertices, double diameter, const SymmetryOptions& options = {});

}  // namespace canomap
