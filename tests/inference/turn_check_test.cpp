// The turn check on an analytic scene: a flat ellipsoid "shell" with a spherical "head" at one end
// resting on a table, its depth image ray-cast exactly. Taken head for tail, the pose is turned
// back; the true pose, and a pose whose turns the depth cannot tell apart, stand.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "canomap/core/camera.hpp"
#include "pose.hpp"

namespace canomap::inference {
namespace {

constexpr double kShell[3] = {0.12, 0.09, 0.04};  // semi-axes, centred at the origin
const Eigen::Vector3d kHead(0.14, 0, 0);
constexpr double kHeadRadius = 0.035;

// Surface points and outward normals of the shell and the head (each outside the other).
void shape(Vertices& v, Vertices& n, bool with_head) {
  std::vector<Eigen::Vector3d> p, q;
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j < 80; ++j) {
      const double th = M_PI * i / 40, ph = 2 * M_PI * j / 80;
      const Eigen::Vector3d u(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      const Eigen::Vector3d s(kShell[0] * u.x(), kShell[1] * u.y(), kShell[2] * u.z());
      if (!with_head || (s - kHead).norm() > kHeadRadius)
        p.push_back(s), q.push_back(Eigen::Vector3d(u.x() / kShell[0], u.y() / kShell[1], u.z() / kShell[2]).normalized());
      const Eigen::Vector3d h = kHead + kHeadRadius * u;
      const Eigen::Vector3d e(h.x() / kShell[0], h.y() / kShell[1], h.z() / kShell[2]);
      if (with_head && e.norm() > 1) p.push_back(h), q.push_back(u);
    }
  v.resize(Eigen::Index(p.size()), 3), n.resize(Eigen::Index(p.size()), 3);
  for (size_t i = 0; i < p.size(); ++i) v.row(Eigen::Index(i)) = p[i].transpose(), n.row(Eigen::Index(i)) = q[i].transpose();
}

// Nearest positive hit of a ray (origin o, direction d, object frame) with the shape.
double hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, bool with_head) {
  double best = INFINITY;
  const Eigen::Vector3d s(1 / kShell[0], 1 / kShell[1], 1 / kShell[2]);
  auto quadric = [&](const Eigen::Vector3d& oo, const Eigen::Vector3d& dd) -> double {  // unit sphere
    const double a = dd.squaredNorm(), b = 2 * oo.dot(dd), c = oo.squaredNorm() - 1, disc = b * b - 4 * a * c;
    if (disc < 0) return double(INFINITY);
    const double t = (-b - std::sqrt(disc)) / (2 * a);
    return t > 0 ? t : double(INFINITY);
  };
  best = std::min(best, quadric(o.cwiseProduct(s), d.cwiseProduct(s)));
  if (with_head) best = std::min(best, quadric((o - kHead) / kHeadRadius, d / kHeadRadius));
  return best;
}

struct Scene {
  CameraIntrinsics camera;
  Plane<float> depth;
  std::vector<Eigen::Vector3d> object_points;  // camera frame, the object's pixels
  Pose T_cam_obj;
};

// The object resting on the table z = 0 (world), turned by `yaw` about the vertical, seen from
// 0.5 m away and 45 degrees up.
Scene render(double yaw, bool with_head) {
  Scene sc;
  sc.camera.width = 160, sc.camera.height = 120, sc.camera.fx = sc.camera.fy = 150, sc.camera.cx = 79.5, sc.camera.cy = 59.5;
  Pose T_world_obj = Pose::Identity();
  T_world_obj.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_world_obj.translation() = Eigen::Vector3d(0.02, 0.01, kShell[2]);
  const Pose T_world_cam = lookAt(Eigen::Vector3d(0.05, -0.35, 0.37), Eigen::Vector3d(0, 0, 0.03), Eigen::Vector3d::UnitZ());
  sc.T_cam_obj = T_world_cam.inverse() * T_world_obj;
  const Pose T_obj_cam = sc.T_cam_obj.inverse();
  sc.depth = Plane<float>(sc.camera.width, sc.camera.height, 0.f);
  for (int v = 0; v < sc.camera.height; ++v)
    for (int u = 0; u < sc.camera.width; ++u) {
      const Eigen::Vector3d d = sc.camera.rayDirection(u, v);  // z = 1: t is the depth
      const double t_obj = hit(T_obj_cam.translation(), T_obj_cam.linear() * d, with_head);
      const Eigen::Vector3d o_w = T_world_cam.translation(), d_w = T_world_cam.linear() * d;
      const double t_table = d_w.z() < 0 ? -o_w.z() / d_w.z() : INFINITY;
      const double t = std::min(t_obj, t_table);
      if (std::isfinite(t)) sc.depth.at(u, v) = float(t);
      if (t_obj <= t_table && std::isfinite(t_obj)) sc.object_points.push_back(t_obj * d);
    }
  return sc;
}

Pose turned(const Pose& T, const Pose& axes, int axis) {
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(M_PI, axes.linear().col(axis)).toRotationMatrix();
  turn.translation() = axes.translation() - turn.linear() * axes.translation();
  return T * turn;
}

double rotationErrorDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180 / M_PI;
}

constexpr double kDiameter = 0.35, kThreshold = 0.05 * kDiameter;

TurnCheck check(const Scene& sc, const Pose& T, bool with_head) {
  Vertices v, n;
  shape(v, n, with_head);
  const PointKdTree tree(v);
  return checkTurns(T, v, n, tree, principalAxes(v), sc.object_points, sc.depth, sc.camera, kDiameter, kThreshold, 0.05);
}

TEST(TurnCheck, HeadForTailIsTurnedBack) {
  for (const double yaw : {0.3, 1.2, 2.5}) {
    const Scene sc = render(yaw, true);
    ASSERT_GT(sc.object_points.size(), 500u);
    Vertices v, n;
    shape(v, n, true);
    const Pose axes = principalAxes(v);
    // The thinnest axis is the vertical one: its half-turn puts the head where the tail is.
    ASSERT_GT(std::abs(axes.linear().col(0).z()), 0.99);
    const Pose wrong = turned(sc.T_cam_obj, axes, 0);
    ASSERT_GT(rotationErrorDeg(wrong, sc.T_cam_obj), 179);
    const TurnCheck c = check(sc, wrong, true);
    ASSERT_EQ(c.turned, 0) << "yaw " << yaw << ": seen through " << c.seen_through[0] << " " << c.seen_through[1] << " " << c.seen_through[2] << " "
                           << c.seen_through[3];
    // The head put where the camera sees the table, and the real head's depth off the mesh.
    EXPECT_GT(c.seen_through[0], 0.01);
    EXPECT_LT(c.seen_through[1], 0.01);
    EXPECT_GT(c.on_surface[1], c.on_surface[0] + 0.03);
    EXPECT_LT(rotationErrorDeg(c.T, sc.T_cam_obj), 3.0) << "yaw " << yaw;
    EXPECT_LT((c.T.translation() - sc.T_cam_obj.translation()).norm(), 0.005) << "yaw " << yaw;
  }
}

TEST(TurnCheck, TheTruePoseStands) {
  for (const double yaw : {0.3, 1.2, 2.5}) {
    const Scene sc = render(yaw, true);
    const TurnCheck c = check(sc, sc.T_cam_obj, true);
    EXPECT_EQ(c.turned, -1) << "yaw " << yaw;
    EXPECT_TRUE(c.T.isApprox(sc.T_cam_obj));
    ASSERT_EQ(c.seen_through.size(), 4u);
    EXPECT_LT(c.seen_through[0], 0.02);
    EXPECT_GT(c.on_surface[0], 0.9);
  }
}

TEST(TurnCheck, TurnsTheDepthCannotTellApartLeaveThePose) {
  // Without the head the shell is the same every way round: no turn is clearly better.
  const Scene sc = render(0.7, false);
  Vertices v, n;
  shape(v, n, false);
  const TurnCheck c = check(sc, turned(sc.T_cam_obj, principalAxes(v), 0), false);
  EXPECT_EQ(c.turned, -1);
}

TEST(TurnCheck, NoDepthPointsNoCheck) {
  const Scene sc = render(0.7, true);
  Vertices v, n;
  shape(v, n, true);
  const PointKdTree tree(v);
  const TurnCheck c = checkTurns(sc.T_cam_obj, v, n, tree, principalAxes(v), {}, sc.depth, sc.camera, kDiameter, kThreshold, 0.05);
  EXPECT_EQ(c.turned, -1);
  EXPECT_TRUE(c.seen_through.empty());
}

}  // namespace
}  // namespace canomap::inference
