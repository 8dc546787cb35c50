// The Laplace-Beltrami operator of a triangle mesh: cotan stiffness on the intrinsic Delaunay
// triangulation of the mesh (Bobenko & Springborn 2007, Fisher et al. 2007) and a lumped mass.
// Plain cotan weights go wrong on the anisotropic triangles of scans; the intrinsic Delaunay
// triangulation has the same vertices and the same surface metric but well-shaped triangles.
#pragma once

#include <Eigen/Sparse>
#include <cstdint>

#include "canomap/core/mesh.hpp"

namespace canomap {

struct LaplacianOptions {
  bool intrinsic_delaunay = true;  // false: plain cotan weights on the input triangles
};

struct Laplacian {
  Eigen::SparseMatrix<double> stiffness;  // L, symmetric positive semi-definite (L = -Delta)
  Eigen::VectorXd mass;                   // lumped (barycentric) vertex areas, m^2
  // The triangulation L was built on (intrinsic: same vertices, flipped edges) and, per face,
  // the length of the edge from corner c to corner c+1. Gradients use these, not positions.
  Faces faces;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> edge_lengths;
  double mean_edge_length = 0;  // of the input mesh, m
  int64_t flips = 0;            // edge flips done to reach the intrinsic Delaunay triangulation
  int64_t vertexCount() const { return mass.size(); }
  Eigen::SparseMatrix<double> massMatrix() const;  // diag(mass)
};

Laplacian buildLaplacian(const Vertices& vertices, const Faces& faces, const LaplacianOptions& options = {});

// Connected components over the faces: a label per vertex (0..count-1) and the count.
struct Components {
  Eigen::VectorXi label;
  int count = 0;
};
Components connectedComponents(int64_t vertex_count, const Faces& faces);

}  // namespace canomap
