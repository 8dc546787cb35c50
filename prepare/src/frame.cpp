#include <Eigen/Eigenvalues>

#include "steps.hpp"

namespace canomap::detail {

Eigen::Matrix4d CanonicalFrame::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = -scale * rotation * center;
  return m;
}

void CanonicalFrame::apply(Vertices& v) const {
  for (Eigen::Index i = 0; i < v.rows(); ++i) v.row(i) = (scale * rotation * (v.row(i).transpose() - center)).transpose();
}

Eigen::Vector3d areaCentroid(const Vertices& v, const Faces& f) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double area = 0;
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    const double A = 0.5 * (b - a).cross(c - a).norm();
    sum += A * (a + b + c) / 3.0;
    area += A;
  }
  return area > 0 ? Eigen::Vector3d(sum / area) : Eigen::Vector3d(v.colwise().mean().transpose());
}

CanonicalFrame computeFrame(const Vertices& v, const Faces& f, FrameMode mode) {
  CanonicalFrame frame;
  if (mode == FrameMode::Keep) return frame;
  const Eigen::Vector3d mu = areaCentroid(v, f);
  // Exact second moment of each triangle: A/12 (sum v_i v_i^T + 9 g g^T), about the centroid.
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  double area = 0;
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)).transpose() - mu, b = v.row(f(i, 1)).transpose() - mu,
                          c = v.row(f(i, 2)).transpose() - mu;
    const double A = 0.5 * (b - a).cross(c - a).norm();
    const Eigen::Vector3d g = (a + b + c) / 3.0;
    second += A / 12.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + 9.0 * g * g.transpose());
    area += A;
  }
  second /= area;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(second);  // ascending eigenvalues
  Eigen::Matrix3d axes;
  for (int k = 0; k < 3; ++k) axes.col(k) = es.eigenvectors().col(2 - k);
  frame.axis_variances = es.eigenvalues().reverse();
  for (int k = 0; k < 2; ++k) {
    double third = 0;
    for (Eigen::Index i = 0; i < f.rows(); ++i) {
      const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
      const double A = 0.5 * (b - a).cross(c - a).norm();
      const double s = ((a + b + c) / 3.0 - mu).dot(axes.col(k));
      third += A * s * s * s;
    }
    if (third < 0) axes.col(k) *= -1.0;
  }
  axes.col(2) = axes.col(0).cross(axes.col(1));
  frame.rotation = axes.transpose();
  frame.center = mu;
  return frame;
}

}  // namespace canomap::detail
