#include "canomap/annotator/symmetry.hpp"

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
  const Vertices r = reflect(v, out.axis, options.center[out.axis]);
  struct Candidate {
    double d2;
    int i, j;
  };
  std::vector<Candidate> candidates;
  candidates.reserve(static_cast<size_t>(n * options.candidates));
  std::vector<int> idx;
  std::vector<double> d2;
  for (int64_t i = 0; i < n; ++i) {
    tree.knn(r.row(i).transpose(), options.candidates, idx, d2);
    for (size_t c = 0; c < idx.size(); ++c) candidates.push_back({d2[c], static_cast<int>(i), idx[c]});
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.d2 != b.d2 ? a.d2 < b.d2 : (a.i != b.i ? a.i < b.i : a.j < b.j);
  });
  out.mirror = Eigen::VectorXi::Constant(n, -1);
  for (const auto& c : candidates) {
    if (out.mirror[c.i] >= 0 || out.mirror[c.j] >= 0) continue;
    out.mirror[c.i] = c.j;
    out.mirror[c.j] = c.i;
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
