// The deformation field on analytic cases: a slab bent about a hinge (the far end hidden from the
// camera, as a bent head behind a shell is), a rigid slab with random wrong matches, and a
// consistent but impossible motion (a region matched to its mirror image).
#include <gtest/gtest.h>

#include <random>

#include "canomap/core/error.hpp"
#include "canomap/inference/deformation.hpp"

namespace canomap {
namespace {

constexpr double kDiameter = 0.3240;  // of the slab below: |(0.3, 0.1, 0.05)|

// A 0.3 x 0.1 x 0.05 m slab as a grid of points (1 cm apart along x and y, 2.5 cm along z).
Vertices slab() {
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i <= 30; ++i)
    for (int j = 0; j <= 10; ++j)
      for (int k = 0; k <= 2; ++k) p.emplace_back(-0.15 + 0.01 * i, -0.05 + 0.01 * j, -0.025 + 0.025 * k);
  Vertices v(Eigen::Index(p.size()), 3);
  for (size_t i = 0; i < p.size(); ++i) v.row(Eigen::Index(i)) = p[i].transpose();
  return v;
}

// The slab bent by `deg` about the line x = 0.02, z = 0 (along y): the part beyond it rotates.
Eigen::Vector3d bent(const Eigen::Vector3d& p, double deg) {
  if (p.x() <= 0.02) return p;
  const Eigen::Vector3d hinge(0.02, 0, 0);
  return hinge + Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()) * (p - hinge);
}

Pose camera() {
  Pose T = Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  T.translation() << 0.05, -0.02, 0.6;
  return T;
}

struct Matches {
  std::vector<Eigen::Vector3d> model, observed;
};

// Every vertex with x < visible_x matched to where it is; then `outliers` random wrong matches.
Matches matches(const Vertices& v, double deg, double visible_x, int outliers, uint64_t seed) {
  Matches m;
  const Pose T = camera();
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d p = v.row(i).transpose();
    if (p.x() >= visible_x) continue;
    m.model.push_back(p);
    m.observed.push_back(T * bent(p, deg));
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<Eigen::Index> any(0, v.rows() - 1);
  for (int k = 0; k < outliers; ++k) {
    m.model.push_back(v.row(any(rng)).transpose());
    m.observed.push_back(T * Eigen::Vector3d(v.row(any(rng)).transpose()));
  }
  return m;
}

TEST(Deformation, ABentSlabsHiddenEndFollowsTheBendItsVisibleSideShows) {
  const Vertices v = slab();
  const Matches m = matches(v, 40, 0.1, 80, 1);
  const double threshold = 0.05 * kDiameter;
  // The object's pose: the unbent side's (as RANSAC on the matches finds it).
  const DeformationFit fit = fitDeformation(m.model, m.observed, camera(), v, kDiameter, threshold);
  ASSERT_FALSE(fit.field.empty());
  EXPECT_GT(fit.inliers, fit.rigid_inliers);
  double worst_tip = 0, worst_tip_rigid = 0, worst_rest = 0;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d p = v.row(i).transpose();
    const Eigen::Vector3d truth = camera() * bent(p, 40);
    const double e = (fit.field.apply(p) - truth).norm();
    if (p.x() > 0.1) worst_tip = std::max(worst_tip, e), worst_tip_rigid = std::max(worst_tip_rigid, (camera() * p - truth).norm());
    if (p.x() < -0.05) worst_rest = std::max(worst_rest, e);
  }
  // The hidden end (x > 0.1, no match of its own) is 9 cm from where the rigid pose puts it.
  EXPECT_GT(worst_tip_rigid, 0.08);
  EXPECT_LT(worst_tip, 0.01);
  // The side that did not bend: exact but for the blend's tails (1.5 mm measured).
  EXPECT_LT(worst_rest, 0.003);
  // The shape in the object's frame: the rigid pose carries it to the field's positions.
  const Vertices shape = fit.field.shapeInObjectFrame(v, camera());
  for (Eigen::Index i = 0; i < v.rows(); i += 37)
    EXPECT_LT((camera() * Eigen::Vector3d(shape.row(i).transpose()) - fit.field.apply(Eigen::Vector3d(v.row(i).transpose()))).norm(), 1e-9);
}

TEST(Deformation, ARigidSlabWithWrongMatchesStaysRigid) {
  const Vertices v = slab();
  const Matches m = matches(v, 0, 1.0, 300, 2);  // every vertex seen, and 300 random wrong matches
  const DeformationFit fit = fitDeformation(m.model, m.observed, camera(), v, kDiameter, 0.05 * kDiameter);
  EXPECT_TRUE(fit.field.empty());
  EXPECT_EQ(fit.inliers, fit.rigid_inliers);
}

TEST(Deformation, AConsistentButImpossibleMotionIsNotABend) {
  // One end's matches point at the other end, turned half a turn about z: a rigid motion that
  // explains them all, rotated 180 degrees and attached nowhere. A network that confuses an
  // object's two ends produces exactly this.
  const Vertices v = slab();
  Matches m = matches(v, 0, 0.05, 0, 3);
  const Pose T = camera();
  const Eigen::Matrix3d half = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d p = v.row(i).transpose();
    if (p.x() < 0.08) continue;
    m.model.push_back(p);
    m.observed.push_back(T * Eigen::Vector3d(half * p));
  }
  const DeformationFit fit = fitDeformation(m.model, m.observed, camera(), v, kDiameter, 0.05 * kDiameter);
  EXPECT_TRUE(fit.field.empty());
  // The same motion at 50 degrees explains as many matches but is attached nowhere either: a
  // shift along the slab's width as well takes its hinge off the mesh.
  Matches shifted = matches(v, 0, 0.05, 0, 4);
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(50 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d p = v.row(i).transpose();
    if (p.x() < 0.08) continue;
    shifted.model.push_back(p);
    shifted.observed.push_back(T * Eigen::Vector3d(turn * p + Eigen::Vector3d(0, 0, 0.2)));
  }
  EXPECT_TRUE(fitDeformation(shifted.model, shifted.observed, camera(), v, kDiameter, 0.05 * kDiameter).field.empty());
}

TEST(Deformation, JsonRoundTripAndMalformedFields) {
  const Vertices v = slab();
  const Matches m = matches(v, 40, 0.1, 0, 5);
  const DeformationField f = fitDeformation(m.model, m.observed, camera(), v, kDiameter, 0.05 * kDiameter).field;
  ASSERT_FALSE(f.empty());
  const DeformationField back = deformationFromJson(deformationToJson(f), "poses.json", "instances[0].deformation");
  ASSERT_EQ(back.nodes.size(), f.nodes.size());
  for (Eigen::Index i = 0; i < v.rows(); i += 11)
    EXPECT_LT((back.apply(Eigen::Vector3d(v.row(i).transpose())) - f.apply(Eigen::Vector3d(v.row(i).transpose()))).norm(), 1e-9);
  EXPECT_TRUE(deformationFromJson(nullptr, "poses.json", "d").empty());
  EXPECT_TRUE(deformationToJson(DeformationField{}).is_null());

  nlohmann::json bad = deformationToJson(f);
  bad["nodes"][2] = {1, 2};
  try {
    deformationFromJson(bad, "poses.json", "instances[0].deformation");
    FAIL() << "a node with two coordinates was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("instances[0].deformation.nodes[2]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("poses.json"), std::string::npos) << e.what();
  }
  bad = deformationToJson(f);
  bad["sigma_m"] = -1;
  EXPECT_THROW(deformationFromJson(bad, "poses.json", "d"), InputError);
  bad = deformationToJson(f);
  bad["T_cam_node"].erase(0);
  EXPECT_THROW(deformationFromJson(bad, "poses.json", "d"), InputError);
}

}  // namespace
}  // namespace canomap
