// Nearest-neighbour queries over 3D points (nanoflann behind a small wrapper).
#pragma once

#include <memory>
#include <vector>

#include "canomap/core/mesh.hpp"

namespace canomap {

class PointKdTree {
 public:
  explicit PointKdTree(const Vertices& points);  // keeps a copy of the points
  ~PointKdTree();
  PointKdTree(PointKdTree&&) noexcept;
  // Indices and squared distances of the k nearest points, nearest first.
  void knn(const Eigen::Vector3d& query, int k, std::vector<int>& index, std::vector<double>& dist2) const;
  int nearest(const Eigen::Vector3d& query, double* dist2 = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canomap
