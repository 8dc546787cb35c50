#include "canomap/core/camera.hpp"

#include <cmath>

namespace canomap {

Eigen::Matrix3d CameraIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

CameraIntrinsics CameraIntrinsics::resized(int new_width, int new_height) const {
  CameraIntrinsics c = *this;
  const double s = double(new_width) / width;
  c.width = new_width;
  c.height = new_height;
  c.fx = fx * s;
  c.fy = fy * s;
  c.cx = (cx - (width - 1) / 2.0) * s + (new_width - 1) / 2.0;
  c.cy = (cy - (height - 1) / 2.0) * s + (new_height - 1) / 2.0;
  return c;
}

Pose lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& world_up, double roll) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(world_up);  // image right; then y = z x x points image-down
  if (x.norm() < 1e-9) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  R = R * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Pose T = Pose::Identity();
  T.linear() = R;
  T.translation() = eye;
  return T;
}

}  // namespace canomap
