#include "canomap/prepare/symmetry.hpp"

#include <algorithm>
#include <numeric>

#include "canomap/core/kdtree.hpp"

namespace canomap {

namespace {
Vertices reflect(const Vertices& v, int axis, double center) {
  Vertices r = v;
  r.col(axis) = (2.0 * center) - v.col(axis).array();
  return r;
}
}  // namespace

SymmetryMap findMirrorSymmetry(const Vertices& v, double diameter, const SymmetryOptions& options) {
  const int64_t n = v.rows();
  const PointKdTree tree(v);
  SymmetryMap out;
  for (int a = 0; a < 3; ++a) {
    if (options.axis >= 0 && a != options.axis) {
      out.axis_residuals[a] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const Vertices r = reflect(v, a, options.center[a]);
    double sum = 0;
    for (int64_t i = 0; i < n; ++i) {
      double d2;
      tree.nearest(r.row(i).transpose(), &d2);
      sum += std::sqrt(d2);
    }
    out.axis_residuals[a] = n ? sum / n : 0;
  }
  if (options.axis >= 0) out.axis = options.axis;
  else out.axis_residuals.minCoeff(&out.axis);

  // Pair vertices greedily, closest candidate pairs first, so that the map is an involution.
  // |R v_i - v_j| = |v_i - R v_j| (R is an isometric involution), so the pair cost is symmetric.
  // One round leaves about a third of a scan's vertices unpaired (their candidates were taken);
  // mapping those to themselves teaches flipped samples wrong labels, so further rounds pair the
  // leftovers among themselves, each round searching only the vertices still unpaired.
  const Vertices r = reflect(v, out.axis, options.center[out.axis]);
  out.mirror = Eigen::VectorXi::Constant(n, -1);
  std::vector<int> unpaired(static_cast<size_t>(n));
  std::iota(unpaired.begin(), unpaired.end(), 0);
  for (int round = 0; round < options.pairing_rounds && unpaired.size() > 1; ++round) {
    Vertices subset(static_cast<Eigen::Index>(unpaired.size()), 3);
    for (size_t k = 0; k < unpaired.size(); ++k) subset.row(static_cast<Eigen::Index>(k)) = v.row(unpaired[k]);
    const PointKdTree sub_tree(subset);
    const int k_near = std::min<int>(options.candidates, static_cast<int>(unpaired.size()));
    struct Candidate {
      double d2;
      int i, j;
    };
    std::vector<Candidate> candidates;
    candidates.reserve(unpaired.size() * static_cast<size_t>(k_near));
    std::vector<int> idx;
    std::vector<double> d2;
    for (int i : unpaired) {
      sub_tree.knn(r.row(i).transpose(), k_near, idx, d2);
      for (size_t c = 0; c < idx.size(); ++c) candidates.push_back({d2[c], i, unpaired[static_cast<size_t>(idx[c])]});
    }
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
      return a.d2 != b.d2 ? a.d2 < b.d2 : (a.i != b.i ? a.i < b.i : a.j < b.j);
    });
    for (const auto& c : candidates) {
      if (out.mirror[c.i] >= 0 || out.mirror[c.j] >= 0) continue;
      // Only the first round may map a vertex to itself (it is then its reflection's nearest
      // vertex: it lies on the plane); later, a leftover's nearest leftover may be itself, far off.
      if (round > 0 && c.i == c.j) continue;
      out.mirror[c.i] = c.j;
      out.mirror[c.j] = c.i;
    }
    std::vector<int> left;
    for (int i : unpaired)
      if (out.mirror[i] < 0) left.push_back(i);
    if (left.size() == unpaired.size()) break;
    unpaired.swap(left);
  }
  int64_t fixed = 0;
  double residual = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (out.mirror[i] < 0) out.mirror[i] = static_cast<int>(i);
    if (out.mirror[i] == i) ++fixed;
    residual += (r.row(i) - v.row(out.mirror[i])).norm();
  }
  out.mean_residual = n ? residual / n : 0;
  out.residual_over_diameter = diameter > 0 ? out.mean_residual / diameter : 0;
  out.fixed_fraction = n ? double(fixed) / n : 0;
  return out;
}

}  // namespace canomap
