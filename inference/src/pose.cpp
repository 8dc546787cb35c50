#include "pose.hpp"

#include <Eigen/Geometry>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <tbb/parallel_for.h>
#include <random>

#include "canomap/core/kdtree.hpp"

namespace canomap::inference {

bool fitRigid(const Points& model, const Points& observed, Pose& T) {
  if (model.cols() < 3 || model.cols() != observed.cols()) return false;
  // Collinear (or coincident) model points leave the rotation about their line free.
  const Eigen::Vector3d mean = model.rowwise().mean();
  const Eigen::Matrix3d cov = (model.colwise() - mean) * (model.colwise() - mean).transpose();
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(ev[1] > 1e-12 * std::max(1e-300, ev[2]))) return false;
  const Eigen::Matrix4d M = Eigen::umeyama(model, observed, false);
  if (!M.allFinite()) return false;
  T.matrix() = M;
  return true;
}

int countInliers(const Points& model, const Points& observed, const Pose& T, double threshold2, std::vector<int>* inliers) {
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  int count = 0;
  if (inliers) inliers->clear();
  for (Eigen::Index i = 0; i < model.cols(); ++i)
    if ((R * model.col(i) + t - observed.col(i)).squaredNorm() < threshold2) {
      ++count;
      if (inliers) inliers->push_back(int(i));
    }
  return count;
}

namespace {

Points columns(const Points& p, const std::vector<int>& idx) {
  Points out(3, Eigen::Index(idx.size()));
  for (size_t k = 0; k < idx.size(); ++k) out.col(Eigen::Index(k)) = p.col(idx[k]);
  return out;
}

}  // namespace

RansacResult ransacRigid(const Points& model, const Points& observed, const RansacOptions& o) {
  RansacResult r;
  const int n = int(model.cols());
  if (n < 3) return r;
  const double thr2 = o.inlier_threshold_m * o.inlier_threshold_m;
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  // The subset hypotheses are scored on.
  std::vector<int> subset;
  if (o.score_sample > 0 && n > o.score_sample) {
    std::vector<int> all(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) all[size_t(i)] = i;
    for (int i = 0; i < o.score_sample; ++i) std::swap(all[size_t(i)], all[size_t(i + int(rng() % uint64_t(n - i)))]);
    subset.assign(all.begin(), all.begin() + o.score_sample);
    std::sort(subset.begin(), subset.end());
  }
  const Points sm = subset.empty() ? model : columns(model, subset), so = subset.empty() ? observed : columns(observed, subset);
  int best = -1;
  Pose best_T = Pose::Identity();
  int needed = o.max_iterations;
  Points m3(3, 3), o3(3, 3);
  for (int it = 0; it < std::min(needed, o.max_iterations); ++it) {
    ++r.iterations;
    const int a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    // A rigid motion keeps pairwise distances: reject samples that cannot be one.
    const int idx[3] = {a, b, c};
    bool consistent = true;
    for (int i = 0; i < 3 && consistent; ++i) {
      const int p = idx[i], q = idx[(i + 1) % 3];
      const double dm = (model.col(p) - model.col(q)).norm(), dob = (observed.col(p) - observed.col(q)).norm();
      consistent = std::abs(dm - dob) < 2 * o.inlier_threshold_m && dm > o.inlier_threshold_m;
    }
    if (!consistent) continue;
    for (int i = 0; i < 3; ++i) m3.col(i) = model.col(idx[i]), o3.col(i) = observed.col(idx[i]);
    Pose T;
    if (!fitRigid(m3, o3, T)) continue;
    const int count = countInliers(sm, so, T, thr2, nullptr);
    if (count > best) {
      best = count;
      best_T = T;
      const double w = double(count) / double(sm.cols());
      const double denom = std::log(std::max(1e-12, 1 - w * w * w));
      needed = denom < 0 ? int(std::ceil(std::log(1 - o.confidence) / denom)) : o.max_iterations;
    }
  }
  if (best < 3 && subset.empty()) return r;
  std::vector<int> inliers;
  countInliers(model, observed, best_T, thr2, &inliers);
  if (inliers.size() < 3) return r;
  for (int k = 0; k < o.refinements; ++k) {
    Pose T;
    if (!fitRigid(columns(model, inliers), columns(observed, inliers), T)) break;
    std::vector<int> next;
    countInliers(model, observed, T, thr2, &next);
    if (next.size() < 3) break;
    best_T = T;
    const bool same = next == inliers;
    inliers = std::move(next);
    if (same) break;
  }
  r.ok = true;
  r.T = best_T;
  r.inliers = inliers;
  double s = 0;
  for (int i : inliers) s += (best_T * Eigen::Vector3d(model.col(i)) - observed.col(i)).squaredNorm();
  r.rms_m = std::sqrt(s / std::max<size_t>(1, inliers.size()));
  return r;
}

RansacResult ransacRigidOrMirror(const Points& model, const Points& mirrored_model, const Points& observed, const RansacOptions& o, bool* mirrored) {
  RansacResult best = ransacRigid(model, observed, o);
  if (mirrored) *mirrored = false;
  if (mirrored_model.cols() == model.cols() && model.cols() > 0) {
    RansacResult m = ransacRigid(mirrored_model, observed, o);
    if (m.ok && (!best.ok || m.inliers.size() > best.inliers.size())) {
      best = std::move(m);
      if (mirrored) *mirrored = true;
    }
  }
  return best;
}

Pose refineIcp(const Vertices& mesh_vertices, const Vertices& mesh_normals, const PointKdTree& tree, const Points& observed, const Pose& T0,
               const IcpOptions& o, double* rms_m, int* pairs_out) {
  Pose T = T0;
  double rms = 0;
  int pairs = 0;
  const double max2 = o.max_distance_m * o.max_distance_m;
  for (int it = 0; it < o.iterations; ++it) {
    // Pairs in the object frame: observed point q (moved back by T^-1) and its nearest vertex.
    const Pose Tinv = T.inverse();
    // The nearest-vertex queries in blocks on all cores; the blocks' sums added in block order
    // (the same result on any core count).
    constexpr Eigen::Index kBlock = 256;
    const Eigen::Index blocks = (observed.cols() + kBlock - 1) / kBlock;
    struct Sums {
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
      double sum2 = 0;
      int pairs = 0;
    };
    std::vector<Sums> partial(static_cast<size_t>(blocks));
    tbb::parallel_for(Eigen::Index(0), blocks, [&](Eigen::Index k) {
      Sums& p = partial[size_t(k)];
      for (Eigen::Index i = k * kBlock; i < std::min(observed.cols(), (k + 1) * kBlock); ++i) {
        const Eigen::Vector3d q = Tinv * Eigen::Vector3d(observed.col(i));
        double d2 = 0;
        const int v = tree.nearest(q, &d2);
        if (d2 > max2) continue;
        const Eigen::Vector3d m = mesh_vertices.row(v).transpose(), nrm = mesh_normals.row(v).transpose();
        // Minimise ((R_d q + t_d - m) . n)^2 over a small motion (omega, t_d) of the observation
        // in the object frame: r = (q - m).n + omega.(q x n) + t_d.n
        const double r = (q - m).dot(nrm);
        Eigen::Matrix<double, 6, 1> J;
        J.head<3>() = q.cross(nrm);
        J.tail<3>() = nrm;
        p.A += J * J.transpose();
        p.b -= J * r;
        p.sum2 += r * r;
        ++p.pairs;
      }
    });
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    double sum2 = 0;
    pairs = 0;
    for (const Sums& p : partial) A += p.A, b += p.b, sum2 += p.sum2, pairs += p.pairs;
    if (pairs < 6) break;
    rms = std::sqrt(sum2 / pairs);
    const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(b);
    if (!x.allFinite()) break;
    Pose D = Pose::Identity();
    const double angle = x.head<3>().norm();
    if (angle > 1e-15) D.linear() = Eigen::AngleAxisd(angle, x.head<3>() / angle).toRotationMatrix();
    D.translation() = x.tail<3>();
    // D moves observations in the object frame: T_obj_cam' = D T_obj_cam, so T_cam_obj' = T D^-1.
    T = T * D.inverse();
    if (angle < 1e-7 && x.tail<3>().norm() < 1e-7) break;
  }
  if (rms_m) *rms_m = rms;
  if (pairs_out) *pairs_out = pairs;
  return T;
}

PnpResult ransacPnp(const Points& model, const std::vector<Eigen::Vector2d>& pixels, const CameraIntrinsics& camera, double reprojection_px,
                    int iterations, uint64_t seed) {
  PnpResult r;
  if (model.cols() < 6) return r;
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (Eigen::Index i = 0; i < model.cols(); ++i) {
    obj.emplace_back(model(0, i), model(1, i), model(2, i));
    img.emplace_back(pixels[size_t(i)].x(), pixels[size_t(i)].y());
  }
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat rvec, tvec, inliers;
  cv::theRNG().state = seed ? seed : 0x12345678u;  // solvePnPRansac draws from OpenCV's RNG
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, iterations, float(reprojection_px), 0.999, inliers, cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || inliers.rows < 6) return r;
  std::vector<cv::Point3d> obj_in;
  std::vector<cv::Point2d> img_in;
  for (int k = 0; k < inliers.rows; ++k) {
    const int i = inliers.at<int>(k);
    r.inliers.push_back(i);
    obj_in.push_back(obj[size_t(i)]);
    img_in.push_back(img[size_t(i)]);
  }
  cv::solvePnPRefineLM(obj_in, img_in, K, cv::noArray(), rvec, tvec);
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r.T.linear()(i, j) = Rm.at<double>(i, j);
    r.T.translation()[i] = tvec.at<double>(i);
  }
  std::vector<cv::Point2d> proj;
  cv::projectPoints(obj_in, rvec, tvec, K, cv::noArray(), proj);
  double s = 0;
  for (size_t k = 0; k < proj.size(); ++k) s += std::pow(proj[k].x - img_in[k].x, 2) + std::pow(proj[k].y - img_in[k].y, 2);
  r.rms_px = std::sqrt(s / std::max<size_t>(1, proj.size()));
  r.ok = r.T.matrix().allFinite() && r.T.translation().z() > 0;
  return r;
}

SeenThrough seenThrough(const std::vector<Eigen::Vector3d>& points, const Plane<float>& depth_m, const CameraIntrinsics& camera, double window_m,
                        double threshold) {
  SeenThrough st;
  const int width = depth_m.width, height = depth_m.height;
  for (const Eigen::Vector3d& q : points) {
    if (!(q.z() > 0)) continue;
    const Eigen::Vector2d uv = camera.project(q);
    const double r = camera.fx * window_m / q.z();
    double nearest = INFINITY;  // the nearest surface in the window around the point
    for (int dj = -2; dj <= 2; ++dj)
      for (int di = -2; di <= 2; ++di) {
        const int u = int(std::lround(uv.x() + 0.5 * di * r)), v = int(std::lround(uv.y() + 0.5 * dj * r));
        if (u < 0 || v < 0 || u >= width || v >= height) continue;
        const double z = depth_m.at(u, v);
        if (z > 0 && std::isfinite(z)) nearest = std::min(nearest, z);
      }
    if (!std::isfinite(nearest)) continue;
    ++st.checked;
    st.through += nearest > q.z() + threshold;
  }
  return st;
}

Pose principalAxes(const Vertices& v) {
  Pose axes = Pose::Identity();
  axes.translation() = v.colwise().mean().transpose();
  const Eigen::MatrixXd centred = v.rowwise() - axes.translation().transpose();
  axes.linear() = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(centred.transpose() * centred).eigenvectors();
  if (axes.linear().determinant() < 0) axes.linear().col(2) = -axes.linear().col(2);
  return axes;
}

TurnCheck checkTurns(const Pose& T0, const Vertices& mesh, const Vertices& normals, const PointKdTree& tree, const Pose& principal,
                     const std::vector<Eigen::Vector3d>& depth_points, const Plane<float>& depth_m, const CameraIntrinsics& camera, double diameter,
                     double threshold, double margin) {
  TurnCheck check;
  check.T = T0;
  if (depth_points.empty()) return check;
  // 400 mesh vertices and the instance's depth points (1,500 at most) judge a hypothesis.
  const Eigen::Index stride = std::max<Eigen::Index>(1, mesh.rows() / 400);
  const double near2 = 0.25 * threshold * threshold;
  auto judge = [&](const Pose& T) {
    const Pose to_object = T.inverse();
    int on = 0;
    double d2 = 0;
    for (const Eigen::Vector3d& p : depth_points) {
      tree.nearest(to_object * p, &d2);
      on += d2 < near2;
    }
    std::vector<Eigen::Vector3d> posed;
    for (Eigen::Index i = 0; i < mesh.rows(); i += stride) posed.push_back(T * Eigen::Vector3d(mesh.row(i).transpose()));
    check.on_surface.push_back(double(on) / double(depth_points.size()));
    check.seen_through.push_back(seenThrough(posed, depth_m, camera, 0.1 * diameter, threshold).fraction());
  };
  judge(T0);
  Points cloud(3, Eigen::Index(depth_points.size()));
  for (size_t i = 0; i < depth_points.size(); ++i) cloud.col(Eigen::Index(i)) = depth_points[i];
  for (int axis = 0; axis < 3; ++axis) {
    Pose turn = Pose::Identity();
    turn.linear() = Eigen::AngleAxisd(M_PI, principal.linear().col(axis).normalized()).toRotationMatrix();
    turn.translation() = principal.translation() - turn.linear() * principal.translation();
    IcpOptions io;
    io.max_distance_m = 2 * threshold;
    io.iterations = 8;  // the turtle's pose step: 24 ms more per image (15 iterations: 59 ms; 500 points: turns that converged worse)
    const Pose T = refineIcp(mesh, normals, tree, cloud, T0 * turn, io);
    judge(T);
    // Better: more depth explained and less mesh seen through, together by more than the margin,
    // and neither clearly worse (a turn that explains more depth by putting mesh where the
    // camera sees the table, or the other way round, is no better).
    const size_t k = check.seen_through.size() - 1, kept = size_t(check.turned + 1);
    auto gain = [&](size_t i) { return (check.on_surface[i] - check.on_surface[0]) + (check.seen_through[0] - check.seen_through[i]); };
    if (gain(k) > margin && gain(k) > gain(kept) && check.on_surface[k] > check.on_surface[0] - 0.01 && check.seen_through[k] < check.seen_through[0] + 0.01)
      check.T = T, check.turned = axis;
  }
  return check;
}

}  // namespace canomap::inference
