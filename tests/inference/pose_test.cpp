// The pose solvers on synthetic correspondences with known answers.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "canomap/core/mesh_io.hpp"
#include "pose.hpp"
#include "test_meshes.hpp"

using namespace canomap;
using namespace canomap::inference;

namespace {

Pose randomPose(std::mt19937_64& rng, double distance = 0.6) {
  std::normal_distribution<double> n(0, 1);
  Pose T = Pose::Identity();
  T.linear() = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1 * n(rng), 0.1 * n(rng), distance);
  return T;
}

double angleDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180 / M_PI;
}

// Points of a 0.3 m object: a scaled random cloud.
Points randomModel(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  Points p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = Eigen::Vector3d(u(rng), 0.6 * u(rng), 0.4 * u(rng));
  return p;
}

}  // namespace

TEST(Pose, ExactPairsGiveThePose) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose T = randomPose(rng);
    const Points M = randomModel(rng, 50);
    const Points X = T * M;
    Pose fit;
    ASSERT_TRUE(fitRigid(M, X, fit));
    EXPECT_LT((fit.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-9);
    RansacOptions o;
    o.inlier_threshold_m = 0.005;
    const RansacResult r = ransacRigid(M, X, o);
    ASSERT_TRUE(r.ok);
    EXPECT_LT((r.T.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ(r.inliers.size(), 50u);
  }
}

TEST(Pose, CollinearPointsAreRefused) {
  Points M(3, 4), X(3, 4);
  for (int i = 0; i < 4; ++i) M.col(i) = Eigen::Vector3d(0.1 * i, 0, 0), X.col(i) = M.col(i);
  Pose T;
  EXPECT_FALSE(fitRigid(M, X, T));
}

TEST(Pose, RansacRecoversThePoseUnder70PercentOutliers) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0, 0.001);
  std::uniform_real_distribution<double> anywhere(-0.2, 0.2);
  for (int trial = 0; trial < 10; ++trial) {
    const Pose T = randomPose(rng);
    const int n = 2000;
    const Points M = randomModel(rng, n);
    Points X = T * M;
    std::vector<bool> outlier(n, false);
    for (int i = 0; i < n; ++i) {
      if (i % 10 < 7) {
        X.col(i) = T * Eigen::Vector3d(anywhere(rng), anywhere(rng), anywhere(rng));  // a wrong match on the object's scale
        outlier[size_t(i)] = true;
      } else {
        X.col(i) += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      }
    }
    RansacOptions o;
    o.inlier_threshold_m = 0.01;
    o.seed = uint64_t(trial);
    const RansacResult r = ransacRigid(M, X, o);
    ASSERT_TRUE(r.ok);
    EXPECT_LT(angleDeg(r.T, T), 0.5) << "trial " << trial;
    EXPECT_LT((r.T.translation() - T.translation()).norm(), 0.001) << "trial " << trial;
    int wrong = 0;
    for (int i : r.inliers) wrong += outlier[size_t(i)];
    EXPECT_LT(wrong, int(0.03 * n));  // only outliers that happen to fall within the threshold
    EXPECT_GT(int(r.inliers.size()), int(0.28 * n));
  }
}

TEST(Pose, APartOnARigidlyMovedSubsetGetsItsOwnPose) {
  // The object's correspondences follow T; those of a part (x > 0.08: its "arm") follow the arm
  // moved by a further rotation about a hinge. RANSAC on all finds the body; on the part's own
  // correspondences it finds the arm's pose.
  std::mt19937_64 rng(3);
  const Pose T = randomPose(rng);
  const Points M = randomModel(rng, 3000);
  Pose hinge = Pose::Identity();
  hinge.translation() = Eigen::Vector3d(0.08, 0, 0);
  const Pose bend = hinge * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()) * hinge.inverse();
  Points X(3, M.cols());
  std::vector<int> part;
  for (Eigen::Index i = 0; i < M.cols(); ++i) {
    const bool in_part = M(0, i) > 0.08;
    X.col(i) = in_part ? Eigen::Vector3d(T * bend * Eigen::Vector3d(M.col(i))) : Eigen::Vector3d(T * Eigen::Vector3d(M.col(i)));
    if (in_part) part.push_back(int(i));
  }
  ASSERT_GT(part.size(), 100u);
  RansacOptions o;
  o.inlier_threshold_m = 0.005;
  const RansacResult body = ransacRigid(M, X, o);
  ASSERT_TRUE(body.ok);
  // Arm points next to the hinge move less than the threshold and pull the fit slightly.
  EXPECT_LT(angleDeg(body.T, T), 0.05);
  Points Mp(3, Eigen::Index(part.size())), Xp(3, Eigen::Index(part.size()));
  for (size_t k = 0; k < part.size(); ++k) Mp.col(Eigen::Index(k)) = M.col(part[k]), Xp.col(Eigen::Index(k)) = X.col(part[k]);
  const RansacResult arm = ransacRigid(Mp, Xp, o);
  ASSERT_TRUE(arm.ok);
  EXPECT_LT((arm.T.matrix() - (T * bend).matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(angleDeg(arm.T, T), 0.6 * 180 / M_PI, 1e-6);
}

TEST(Pose, TheMirroredSetIsDetectedOnASymmetricShape) {
  // A shape symmetric about x = 0; the matches name each point's mirror vertex, as a network that
  // confuses left and right does. Only the mirrored set is consistent with a rigid motion.
  std::mt19937_64 rng(4);
  const int half = 800;
  Points half_pts = randomModel(rng, half);
  for (int i = 0; i < half; ++i) half_pts(0, i) = std::abs(half_pts(0, i)) + 0.01;
  Points M(3, 2 * half);
  std::vector<int> mirror(static_cast<size_t>(2 * half));
  for (int i = 0; i < half; ++i) {
    M.col(i) = half_pts.col(i);
    M.col(half + i) = Eigen::Vector3d(-half_pts(0, i), half_pts(1, i), half_pts(2, i));
    mirror[size_t(i)] = half + i, mirror[size_t(half + i)] = i;
  }
  const Pose T = randomPose(rng);
  const Points X = T * M;
  Points matched(3, M.cols()), matched_mirror(3, M.cols());
  for (Eigen::Index i = 0; i < M.cols(); ++i) matched.col(i) = M.col(mirror[size_t(i)]), matched_mirror.col(i) = M.col(i);
  RansacOptions o;
  o.inlier_threshold_m = 0.005;
  bool mirrored = false;
  const RansacResult r = ransacRigidOrMirror(matched, matched_mirror, X, o, &mirrored);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(mirrored);
  EXPECT_LT((r.T.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  // And the plain set is kept when it is the right one.
  const RansacResult plain = ransacRigidOrMirror(matched_mirror, matched, X, o, &mirrored);
  EXPECT_FALSE(mirrored);
  EXPECT_LT((plain.T.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Pose, IcpConvergesOnTheArmadillo) {
  // A real scan (libcgal-demo's armadillo, 0.3 m) seen from one side: the observed points are
  // the camera-facing vertices at the true pose; ICP starts 3 degrees and 8 mm off.
  TriangleMesh mesh = loadMesh(canomap::test::cgalMeshDir() / "armadillo.off");
  const double scale = 0.3 / vertexDiameter(mesh.vertices);
  mesh.vertices = ((mesh.vertices.rowwise() - mesh.vertices.colwise().mean()) * scale).eval();
  const Vertices normals = vertexNormals(mesh.vertices, mesh.faces);
  std::mt19937_64 rng(5);
  const Pose T = randomPose(rng);
  std::vector<Eigen::Vector3d> seen;
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); i += 3) {
    const Eigen::Vector3d p = T * Eigen::Vector3d(mesh.vertices.row(i).transpose());
    if ((T.linear() * normals.row(i).transpose()).dot(p) < 0) seen.push_back(p);
  }
  Points X(3, Eigen::Index(seen.size()));
  for (size_t i = 0; i < seen.size(); ++i) X.col(Eigen::Index(i)) = seen[i];
  Pose start = T;
  start.linear() = T.linear() * Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  start.translation() += Eigen::Vector3d(0.005, -0.004, 0.005);
  IcpOptions o;
  o.iterations = 40;
  o.max_distance_m = 0.03;
  double rms = 1;
  const PointKdTree tree(mesh.vertices);
  const Pose fit = refineIcp(mesh.vertices, normals, tree, X, start, o, &rms);
  EXPECT_LT(angleDeg(fit, T), 0.1);
  EXPECT_LT((fit.translation() - T.translation()).norm(), 0.0005);
  EXPECT_LT(rms, 1e-4);
}

TEST(Pose, PnpRecoversThePoseFromPixelsWithOutliers) {
  std::mt19937_64 rng(6);
  CameraIntrinsics cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 600, cam.cx = 319.5, cam.cy = 239.5;
  const Pose T = randomPose(rng, 0.7);
  const Points M = randomModel(rng, 1000);
  std::vector<Eigen::Vector2d> px;
  std::uniform_real_distribution<double> u(0, 640), v(0, 480);
  std::normal_distribution<double> noise(0, 0.5);
  for (Eigen::Index i = 0; i < M.cols(); ++i) {
    if (i % 2) px.emplace_back(u(rng), v(rng));  // 50% outliers
    else px.push_back(cam.project(T * Eigen::Vector3d(M.col(i))) + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  const PnpResult r = ransacPnp(M, px, cam, 4.0, 1000, 7);
  ASSERT_TRUE(r.ok);
  EXPECT_LT(angleDeg(r.T, T), 1.0);
  EXPECT_LT((r.T.translation() - T.translation()).norm(), 0.01);
  EXPECT_GT(r.inliers.size(), 450u);
}
