#include "canomap/core/kdtree.hpp"

#include <nanoflann.hpp>

namespace canomap {

namespace {
struct Cloud {
  Vertices points;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points.rows()); }
  double kdtree_get_pt(size_t i, size_t d) const { return points(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d)); }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 3, uint32_t>;
}  // namespace

struct PointKdTree::Impl {
  Cloud cloud;
  std::unique_ptr<Tree> tree;
};

PointKdTree::PointKdTree(const Vertices& points) : impl_(std::make_unique<Impl>()) {
  impl_->cloud.points = points;
  impl_->tree = std::make_unique<Tree>(3, impl_->cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  impl_->tree->buildIndex();
}
PointKdTree::~PointKdTree() = default;
PointKdTree::PointKdTree(PointKdTree&&) noexcept = default;

void PointKdTree::knn(const Eigen::Vector3d& query, int k, std::vector<int>& index, std::vector<double>& dist2) const {
  std::vector<uint32_t> idx(k);
  dist2.assign(k, 0.0);
  const size_t found = impl_->tree->knnSearch(query.data(), static_cast<size_t>(k), idx.data(), dist2.data());
  index.assign(idx.begin(), idx.begin() + static_cast<long>(found));
  dist2.resize(found);
}

int PointKdTree::nearest(const Eigen::Vector3d& query, double* dist2) const {
  uint32_t idx = 0;
  double d2 = 0;
  impl_->tree->knnSearch(query.data(), 1, &idx, &d2);
  if (dist2) *dist2 = d2;
  return static_cast<int>(idx);
}

}  // namespace canomap
