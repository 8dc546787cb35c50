#include "canomap/inference/deformation.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "canomap/core/error.hpp"
#include "canomap/core/frame_spec.hpp"
#include "pose.hpp"

namespace canomap {

namespace {

// Whether two poses of a mesh agree within tolerance_m at a vertex (a hinge) that lies within
// reach_m of the regions each pose explains (model points of their matches): a bend's fold lies
// between the part that bent and the part that did not.
bool attached(const Pose& A, const Pose& B, const Vertices& vertices, const std::vector<Eigen::Vector3d>& near_a, const std::vector<Eigen::Vector3d>& near_b,
              double tolerance_m, double reach_m) {
  auto near = [&](const Eigen::Vector3d& v, const std::vector<Eigen::Vector3d>& pts) {
    for (const Eigen::Vector3d& p : pts)
      if ((p - v).squaredNorm() < reach_m * reach_m) return true;
    return false;
  };
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    const Eigen::Vector3d v = vertices.row(i).transpose();
    if ((A * v - B * v).squaredNorm() < tolerance_m * tolerance_m && near(v, near_a) && near(v, near_b)) return true;
  }
  return false;
}

}  // namespace

Eigen::Vector3d DeformationField::apply(const Eigen::Vector3d& p) const {
  if (nodes.empty()) return p;
  // Weights relative to the nearest node, so that a point far from all of them still has one.
  double d_min = INFINITY;
  for (const Eigen::Vector3d& c : nodes) d_min = std::min(d_min, (p - c).squaredNorm());
  const double inv = 1.0 / (2 * sigma_m * sigma_m);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double W = 0;
  for (size_t k = 0; k < nodes.size(); ++k) {
    const double w = std::exp(-((p - nodes[k]).squaredNorm() - d_min) * inv);
    sum += w * (T_cam_node[k] * p);
    W += w;
  }
  return sum / W;
}

Vertices DeformationField::apply(const Vertices& v) const {
  Vertices out(v.rows(), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i) out.row(i) = apply(Eigen::Vector3d(v.row(i).transpose())).transpose();
  return out;
}

Vertices DeformationField::shapeInObjectFrame(const Vertices& v, const Pose& T_cam_obj) const {
  if (empty()) return v;
  const Pose T_obj_cam = T_cam_obj.inverse();
  Vertices out(v.rows(), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i) out.row(i) = (T_obj_cam * apply(Eigen::Vector3d(v.row(i).transpose()))).transpose();
  return out;
}

DeformationFit fitDeformation(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed, const Pose& T_cam_obj,
                              const Vertices& vertices, double diameter_m, double threshold_m, const DeformationOptions& o) {
  DeformationFit fit;
  const size_t N = model.size();
  const double thr2 = threshold_m * threshold_m;
  for (size_t i = 0; i < N; ++i) fit.rigid_inliers += (T_cam_obj * model[i] - observed[i]).squaredNorm() < thr2;
  fit.inliers = fit.rigid_inliers;
  if (N < 6 || vertices.rows() < 4 || o.nodes < 2) return fit;

  DeformationField field;
  field.sigma_m = o.sigma_fraction * diameter_m;
  {  // farthest-point samples of the mesh, from the vertex nearest its centroid
    const Eigen::Vector3d centroid = vertices.colwise().mean().transpose();
    Eigen::Index first = 0;
    (vertices.rowwise() - centroid.transpose()).rowwise().squaredNorm().minCoeff(&first);
    for (Eigen::Index i : farthestPoints(vertices, o.nodes, first)) field.nodes.push_back(vertices.row(i).transpose());
  }

  // The motions: the rigid pose, then rigid motions of what the previous ones leave unexplained
  // (sequential RANSAC; a bent object is rigid on either side of its bend).
  std::vector<Pose> motions{T_cam_obj};
  std::vector<std::vector<uint8_t>> explains;
  auto explained = [&](const Pose& T) {
    std::vector<uint8_t> e(N);
    for (size_t i = 0; i < N; ++i) e[i] = (T * model[i] - observed[i]).squaredNorm() < thr2;
    return e;
  };
  explains.push_back(explained(T_cam_obj));
  std::vector<uint8_t> taken = explains[0];
  for (int m = 1; m < o.max_motions; ++m) {
    std::vector<Eigen::Vector3d> rm, ro;
    for (size_t i = 0; i < N; ++i)
      if (!taken[i]) rm.push_back(model[i]), ro.push_back(observed[i]);
    if (int(rm.size()) < o.min_extra_inliers) break;
    inference::Points M(3, Eigen::Index(rm.size())), X(3, Eigen::Index(rm.size()));
    for (size_t i = 0; i < rm.size(); ++i) M.col(Eigen::Index(i)) = rm[i], X.col(Eigen::Index(i)) = ro[i];
    inference::RansacOptions ropt;
    ropt.inlier_threshold_m = threshold_m;
    ropt.max_iterations = o.iterations;
    ropt.seed = o.seed + uint64_t(m);
    const inference::RansacResult r = inference::ransacRigid(M, X, ropt);
    if (!r.ok || int(r.inliers.size()) < o.min_extra_inliers) break;
    const std::vector<uint8_t> by_motion = explained(r.T);
    for (size_t i = 0; i < N; ++i) taken[i] = taken[i] || by_motion[i];
    // A region that bent moved by a bounded rotation and stays attached to the rest: the two
    // motions agree somewhere on the mesh (the hinge). Mutually consistent wrong matches give
    // motions that do neither; they are skipped.
    const double angle = Eigen::AngleAxisd((T_cam_obj.linear().transpose() * r.T.linear()).eval()).angle();
    // At most 400 model points of each motion's inliers stand for its region.
    auto region = [&](const std::vector<uint8_t>& in) {
      std::vector<Eigen::Vector3d> pts;
      size_t count = size_t(std::count(in.begin(), in.end(), uint8_t(1))), stride = std::max<size_t>(1, count / 400), k = 0;
      for (size_t i = 0; i < N; ++i)
        if (in[i] && k++ % stride == 0) pts.push_back(model[i]);
      return pts;
    };
    if (angle < o.min_bend_deg * M_PI / 180 || angle > o.max_bend_deg * M_PI / 180 ||
        !attached(T_cam_obj, r.T, vertices, region(explains[0]), region(by_motion), o.hinge_fraction * diameter_m, o.hinge_reach_fraction * diameter_m))
      continue;
    motions.push_back(r.T);
    explains.push_back(by_motion);
  }
  if (motions.size() < 2) return fit;

  // Each node takes the motion that explains most of the matches near it (by weight relative to
  // the nearest match: a hidden region's nearest evidence may be far away, and its relative
  // weights still say which is nearest); the rigid pose unless another clearly does better.
  const double inv = 1.0 / (2 * field.sigma_m * field.sigma_m);
  for (const Eigen::Vector3d& c : field.nodes) {
    double d_min = INFINITY;
    for (size_t i = 0; i < N; ++i) d_min = std::min(d_min, (model[i] - c).squaredNorm());
    std::vector<double> score(motions.size(), 0.0);
    for (size_t i = 0; i < N; ++i) {
      const double w = std::exp(-((model[i] - c).squaredNorm() - d_min) * inv);
      for (size_t m = 0; m < motions.size(); ++m) score[m] += w * explains[m][i];
    }
    size_t best = 0;
    for (size_t m = 1; m < motions.size(); ++m)
      if (score[m] > o.min_gain * score[0] && score[m] > score[best]) best = m;
    field.T_cam_node.push_back(motions[best]);
  }
  int inliers = 0;
  for (size_t i = 0; i < N; ++i) inliers += (field.apply(model[i]) - observed[i]).squaredNorm() < thr2;
  fit.inliers = inliers;
  if (inliers >= o.min_inlier_ratio * fit.rigid_inliers && inliers - fit.rigid_inliers >= o.min_extra_inliers) fit.field = std::move(field);
  return fit;
}

nlohmann::json deformationToJson(const DeformationField& field) {
  if (field.empty()) return nullptr;
  nlohmann::json nodes = nlohmann::json::array(), poses = nlohmann::json::array();
  for (size_t k = 0; k < field.nodes.size(); ++k) {
    nodes.push_back({field.nodes[k].x(), field.nodes[k].y(), field.nodes[k].z()});
    poses.push_back(poseToJson4x4(field.T_cam_node[k]));
  }
  return {{"nodes", nodes}, {"T_cam_node", poses}, {"sigma_m", field.sigma_m}};
}

DeformationField deformationFromJson(const nlohmann::json& j, const std::filesystem::path& file, const std::string& name) {
  DeformationField f;
  if (j.is_null()) return f;
  if (!j.is_object() || !j.contains("nodes") || !j.contains("T_cam_node") || !j.contains("sigma_m"))
    throw InputError(file, name, "expected null or {nodes, T_cam_node, sigma_m}");
  const nlohmann::json &nodes = j["nodes"], &poses = j["T_cam_node"];
  if (!nodes.is_array() || !poses.is_array() || nodes.size() != poses.size() || nodes.empty())
    throw InputError(file, name, "nodes and T_cam_node must be arrays of the same, non-zero length");
  if (!j["sigma_m"].is_number() || !(j["sigma_m"].get<double>() > 0)) throw InputError(file, name + ".sigma_m", "expected a positive number");
  f.sigma_m = j["sigma_m"].get<double>();
  for (size_t k = 0; k < nodes.size(); ++k) {
    const std::string at = name + ".nodes[" + std::to_string(k) + "]";
    if (!nodes[k].is_array() || nodes[k].size() != 3 || !nodes[k][0].is_number() || !nodes[k][1].is_number() || !nodes[k][2].is_number())
      throw InputError(file, at, "expected [x, y, z]");
    f.nodes.emplace_back(nodes[k][0].get<double>(), nodes[k][1].get<double>(), nodes[k][2].get<double>());
    f.T_cam_node.push_back(poseFromJson4x4(poses[k], file, name + ".T_cam_node[" + std::to_string(k) + "]"));
  }
  return f;
}

}  // namespace canomap
