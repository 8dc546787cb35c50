// Resting poses, deformations and FrameSpec round trips.
#include <gtest/gtest.h>

#include <cmath>

#include "canomap/core/error.hpp"
#include "canomap/core/frame_spec.hpp"
#include "placement.hpp"

namespace canomap::generator {
namespace {

TEST(RestingPoses, BoxRestsOnItsSixFacesLargestMostOften) {
  const TriangleMesh box = primitiveMesh("box");  // 0.6 x 0.4 x 0.3 before scaling to unit diameter
  const Eigen::Vector3d com = centreOfMass(box.vertices, box.faces);
  EXPECT_LT(com.norm(), 1e-12);
  const auto rests = restingPoses(box.vertices, com);
  ASSERT_EQ(rests.size(), 6u);
  double total = 0, pz = 0, px = 0;
  for (const auto& r : rests) {
    total += r.probability;
    if (std::abs(r.down.z()) > 0.99) pz += r.probability;  // the 0.6 x 0.4 faces
    if (std::abs(r.down.x()) > 0.99) px += r.probability;  // the 0.4 x 0.3 faces
  }
  EXPECT_NEAR(total, 1.0, 1e-12);
  EXPECT_GT(pz, px);
  // Solid angle of a 0.6 x 0.4 face from the centre of a 0.6 x 0.4 x 0.3 box, both faces, / 4 pi.
  auto face = [](double a, double b, double d) { return 4 * std::atan(a * b / (4 * d * std::sqrt(d * d + a * a / 4 + b * b / 4))); };
  EXPECT_NEAR(pz, 2 * face(0.6, 0.4, 0.15) / (4 * M_PI), 1e-9);
}

TEST(RestingPoses, ConeStandsOnItsBaseOrLiesOnItsSide) {
  const TriangleMesh cone = primitiveMesh("cone");
  const auto rests = restingPoses(cone.vertices, centreOfMass(cone.vertices, cone.faces));
  bool base = false;
  for (const auto& r : rests) base |= r.down.z() < -0.99;
  EXPECT_TRUE(base);
  const Eigen::Matrix3d R = restingRotation(rests[0].down, 0.3);
  EXPECT_NEAR((R * rests[0].down - Eigen::Vector3d(0, 0, -1)).norm(), 0, 1e-12);
}

TEST(Deformation, BendKeepsLengthsAlongTheAxisAndLeavesTheOtherSideAlone) {
  // A strip of points along x: bending by 90 degrees over radius 0.1 keeps distances along it.
  Vertices strip(101, 3);
  for (int i = 0; i <= 100; ++i) strip.row(i) << -0.5 + 0.01 * i, 0, 0;
  DeformationSpec d;
  d.kind = "bend";
  d.origin = Eigen::Vector3d::Zero();
  d.normal = Eigen::Vector3d::UnitX();
  d.toward = Eigen::Vector3d::UnitZ();
  d.angle = M_PI / 2;
  d.radius = 0.1;
  const Vertices bent = deformVertices(strip, d);
  for (int i = 0; i <= 50; ++i) EXPECT_EQ(bent.row(i), strip.row(i));
  double length = 0;
  for (int i = 50; i < 100; ++i) length += (bent.row(i + 1) - bent.row(i)).norm();
  EXPECT_NEAR(length, 0.5, 2e-4);  // chords of the arc are a hair shorter than the arc
  // The far end: up the arc (R = 0.1 in z after pi/2) and on along +z.
  EXPECT_NEAR(bent(100, 0), 0.1, 1e-12);
  EXPECT_NEAR(bent(100, 2), 0.1 + (0.5 - 0.1 * M_PI / 2), 1e-12);
}

TEST(FrameSpecJson, RoundTripsExactly) {
  FrameSpec s;
  s.frame = 1234;
  s.scene_id = 1, s.im_id = 234;
  s.seed = 0xFEDCBA9876543210ull;
  s.cycles_seed = 99;
  s.T_world_cam = lookAt({0.3, -0.4, 0.5}, {0, 0, 0.05}, {0, 0, 1}, 0.1);
  s.environment_map = "/usr/share/blender/datafiles/studiolights/world/city.exr";
  s.lights.push_back({{1, 2, 3}, 120.5, 0.2, {1, 0.9, 0.8}});
  InstanceSpec t;
  t.obj_id = 1, t.model = "duck";
  t.T_world_obj.linear() = Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  t.deformation.kind = "smooth", t.deformation.amplitude = 0.003, t.deformation.wavelength = 0.1, t.deformation.waves = 4, t.deformation.seed = 17;
  s.instances.push_back(t);
  InstanceSpec c;
  c.target = false, c.model = "torus", c.scale = 0.07;
  c.material.pattern = "checker";
  s.instances.push_back(c);
  const FrameSpec r = frameSpecFromJson(toJson(s), "test.json");
  EXPECT_EQ(toJson(r).dump(), toJson(s).dump());
  EXPECT_EQ(r.seed, s.seed);
  EXPECT_TRUE(r.T_world_cam.isApprox(s.T_world_cam, 0));
  // A broken spec names its field.
  nlohmann::json bad = toJson(s);
  bad["instances"][1]["material"]["pattern"] = "plaid";
  try {
    frameSpecFromJson(bad, "bad.json");
    FAIL() << "accepted an unknown pattern";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "instances[1].material.pattern");
  }
}

}  // namespace
}  // namespace canomap::generator
