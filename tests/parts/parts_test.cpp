// parts/: geodesic balls (against brute force over the bundle's geodesics and against the sphere's
// exact great-circle distances), mirroring through the symmetry map, parts.json validation and
// atomic saves with a backup.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <unistd.h>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/parts/parts.hpp"
#include "canomap/prepare/prepare.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// One sphere bundle (radius 0.05 m, 642 vertices, mirror-symmetric) shared by the tests.
const fs::path& sphereBundle() {
  static const fs::path dir = [] {
    // One folder per process: ctest runs each test of this file as its own process, in parallel.
    const fs::path d = test::scratchDir("parts_sphere_" + std::to_string(getpid()));
    writePly(d / "sphere.ply", test::icosphere(3, 0.05), false);
    PrepareOptions o;
    o.lbo_eigenpairs = 16;
    o.show_progress = false;
    o.frame = FrameMode::Keep;
    prepareObject(d / "sphere.ply", d / "bundle", o);
    return d / "bundle";
  }();
  return dir;
}

std::string errorOf(const json& doc, int64_t n = 642) {
  try {
    parsePartSet(doc, "parts.json", n);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

json onePart(json overrides = json::object()) {
  json p = {{"name", "a"}, {"seed_vertices", {1}}, {"geodesic_radius_m", 0.01}, {"vertices", {1, 2}}};
  for (auto& [k, v] : overrides.items()) p[k] = v;
  return {{"version", 1}, {"object", "sphere"}, {"parts", {p}}};
}

TEST(Parts, GeodesicBallIsTheBruteForceSetOverTheBundlesGeodesics) {
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const auto geo = bundle.geodesics();
  const int64_t n = geo->size();
  ASSERT_EQ(n, 642);
  for (const std::vector<int32_t>& seeds : std::vector<std::vector<int32_t>>{{0}, {5, 300}, {10, 11, 12}})
    for (double r : {0.0, 0.005, 0.02, 0.06, 1.0}) {
      std::vector<int32_t> expected;
      for (int32_t v = 0; v < n; ++v) {
        double d = INFINITY;
        for (int32_t s : seeds) d = std::min(d, double(geo->at(s, v)));
        if (d <= r || std::find(seeds.begin(), seeds.end(), v) != seeds.end()) expected.push_back(v);
      }
      EXPECT_EQ(geodesicBall(*geo, seeds, r), expected) << seeds.size() << " seeds, r " << r;
    }
  EXPECT_EQ(geodesicBall(*geo, {7}, 0.0), std::vector<int32_t>{7});  // radius 0: the seed alone
  EXPECT_EQ(int64_t(geodesicBall(*geo, {7}, 1.0).size()), n);        // beyond the diameter: everything
}

TEST(Parts, GeodesicBallOnASphereIsTheSphericalCap) {
  // On a sphere of radius R the exact geodesic is R * angle: the ball must hold every vertex well
  // inside the cap and none well outside (the margin is the heat method's error, ~2% of R*pi).
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const TriangleMesh mesh = bundle.canonicalMesh();
  const double R = 0.05, margin = 0.03 * R * M_PI;
  const int32_t seed = 0;
  const Eigen::Vector3d s = mesh.vertices.row(seed).normalized();
  for (double r : {0.02, 0.05, 0.1}) {
    const std::vector<int32_t> ball = geodesicBall(*bundle.geodesics(), {seed}, r);
    int inside = 0;
    for (int32_t v = 0; v < mesh.vertexCount(); ++v) {
      const double exact = R * std::acos(std::clamp(s.dot(mesh.vertices.row(v).normalized()), -1.0, 1.0));
      const bool in = std::binary_search(ball.begin(), ball.end(), v);
      if (exact < r - margin) {
        EXPECT_TRUE(in) << "vertex " << v << " at " << exact << " m, radius " << r;
      }
      if (exact > r + margin) {
        EXPECT_FALSE(in) << "vertex " << v << " at " << exact << " m, radius " << r;
      }
      inside += in;
    }
    // The cap's share of the sphere's area, (1 - cos(r/R)) / 2, against the share of vertices.
    const double share = 0.5 * (1 - std::cos(r / R));
    EXPECT_NEAR(double(inside) / mesh.vertexCount(), share, 0.04 + 0.25 * share) << "radius " << r;
  }
}

TEST(Parts, MirrorMapsSeedsThroughTheSymmetryAndIsAnInvolution) {
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const std::vector<int32_t> sym = bundle.symmetry();
  ASSERT_EQ(int64_t(sym.size()), bundle.vertexCount());
  const auto geo = bundle.geodesics();
  const PartDefinition left = makePart("left_hand", {3, 40}, 0.02, *geo);
  const PartDefinition right = mirrorPart(left, mirroredName(left.name), sym, *geo);
  EXPECT_EQ(right.name, "right_hand");
  EXPECT_EQ(right.seed_vertices, (std::vector<int32_t>{sym[3], sym[40]}));
  EXPECT_EQ(right.geodesic_radius_m, left.geodesic_radius_m);
  EXPECT_EQ(right.vertices, geodesicBall(*geo, right.seed_vertices, 0.02));
  const PartDefinition back = mirrorPart(right, mirroredName(right.name), sym, *geo);
  EXPECT_EQ(back.name, "left_hand");
  EXPECT_EQ(back.seed_vertices, left.seed_vertices);
  EXPECT_EQ(back.vertices, left.vertices);
  // The mirror plane maps the part's vertices too: most of them onto the mirrored ball.
  int mapped_in = 0;
  for (int32_t v : left.vertices) mapped_in += std::binary_search(right.vertices.begin(), right.vertices.end(), sym[size_t(v)]);
  EXPECT_GT(mapped_in, 0.9 * double(left.vertices.size()));
}

TEST(Parts, MirroredNames) {
  EXPECT_EQ(mirroredName("left_hand"), "right_hand");
  EXPECT_EQ(mirroredName("right_foot"), "left_foot");
  EXPECT_EQ(mirroredName("LeftEar"), "RightEar");
  EXPECT_EQ(mirroredName("hand_l"), "hand_r");
  EXPECT_EQ(mirroredName("hand.R"), "hand.L");
  EXPECT_EQ(mirroredName("belly"), "belly_mirror");
}

TEST(Parts, ParseRejectsBadFilesNamingTheField) {
  EXPECT_EQ(errorOf(onePart()), "");
  EXPECT_NE(errorOf(onePart({{"name", "a b"}})).find("parts[0].name"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"name", ""}})).find("parts[0].name"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"seed_vertices", {642}}})).find("parts[0].seed_vertices: vertex 642 is outside"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"seed_vertices", json::array()}})).find("parts[0].seed_vertices"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"vertices", {1, -3}}})).find("parts[0].vertices"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"vertices", {1.5}}})).find("parts[0].vertices"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"geodesic_radius_m", -1}})).find("parts[0].geodesic_radius_m"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"color", "blue"}})).find("parts[0].color"), std::string::npos);
  EXPECT_NE(errorOf(onePart({{"typo", 1}})).find("parts[0].typo: unknown key"), std::string::npos);
  json doc = onePart();
  doc["version"] = 2;
  EXPECT_NE(errorOf(doc).find("version"), std::string::npos);
  doc = onePart();
  doc["parts"].push_back(doc["parts"][0]);
  EXPECT_NE(errorOf(doc).find("parts[1].name: a second part named 'a'"), std::string::npos);
  doc = onePart();
  doc["parts"][0].erase("vertices");
  EXPECT_NE(errorOf(doc).find("parts[0].vertices: missing"), std::string::npos);
  EXPECT_NO_THROW(parsePartSet(doc, "request", 642, /*require_vertices=*/false));
  // Every error names the file.
  EXPECT_EQ(errorOf(onePart({{"name", "/"}})).rfind("parts.json", 0), 0u);
}

TEST(Parts, ReadChecksTheObjectAndTheVertexCount) {
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const fs::path dir = test::scratchDir("parts_read");
  json doc = onePart();
  doc["object"] = "not-" + bundle.name();
  writeFileAtomic(dir / "other.json", doc.dump());
  EXPECT_THROW(readPartSet(dir / "other.json", bundle), InputError);
  writeFileAtomic(dir / "broken.json", "{\"parts\": [");
  EXPECT_THROW(readPartSet(dir / "broken.json", bundle), InputError);
  EXPECT_THROW(readPartSet(dir / "missing.json", bundle), InputError);
  EXPECT_TRUE(readPartSetOrEmpty(dir / "missing.json", bundle).parts.empty());
  doc = onePart({{"seed_vertices", {641}}, {"vertices", {641}}});
  doc["object"] = bundle.name();
  writeFileAtomic(dir / "ok.json", doc.dump());
  EXPECT_EQ(readPartSet(dir / "ok.json", bundle).parts.at(0).vertices, std::vector<int32_t>{641});
  EXPECT_THROW(readPartSet(dir / "ok.json", 641), InputError);  // a smaller mesh: 641 is out of range
}

TEST(Parts, WriteIsAtomicRoundTripsAndKeepsTheBackup) {
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const fs::path dir = test::scratchDir("parts_write");
  PartSet set{bundle.name(), {makePart("head", {0}, 0.01, *bundle.geodesics(), "#ff0000")}};
  writePartSet(dir / "parts.json", set);
  EXPECT_FALSE(fs::exists(dir / "parts.json.bak"));
  const std::string first = readFile(dir / "parts.json");
  set.parts.push_back(makePart("tail", {9, 10}, 0.015, *bundle.geodesics()));
  writePartSet(dir / "parts.json", set);
  EXPECT_EQ(readFile(dir / "parts.json.bak"), first);
  const PartSet back = readPartSet(dir / "parts.json", bundle);
  ASSERT_EQ(back.parts.size(), 2u);
  EXPECT_EQ(back.parts[0].color, "#ff0000");
  EXPECT_EQ(back.parts[1].seed_vertices, (std::vector<int32_t>{9, 10}));
  EXPECT_EQ(back.parts[1].vertices, set.parts[1].vertices);
  EXPECT_EQ(back.parts[1].geodesic_radius_m, 0.015);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += 1, (void)e;
  EXPECT_EQ(files, 2);  // parts.json and parts.json.bak, no temporary left behind
}

TEST(Parts, GraspPointsAndNearestVertex) {
  const ObjectBundle bundle = ObjectBundle::open(sphereBundle());
  const double d = bundle.diameterM();
  PartDefinition p;
  p.seed_vertices = {4};
  p.geodesic_radius_m = 0.02 * d;
  EXPECT_TRUE(isGraspPoint(p, d));
  p.geodesic_radius_m = 0.05 * d;
  EXPECT_FALSE(isGraspPoint(p, d));
  p.geodesic_radius_m = 0.01 * d;
  p.seed_vertices = {4, 5};
  EXPECT_FALSE(isGraspPoint(p, d));
  const TriangleMesh mesh = bundle.canonicalMesh();
  for (int32_t v : {0, 17, 400}) EXPECT_EQ(nearestVertex(mesh.vertices, mesh.vertices.row(v).transpose() * 1.02), v);
}

TEST(Parts, PointsOfTheScanResolveThroughTheCanonicalTransform) {
  // A scan in centimetres, off-centre and turned: prepare's PCA frame moves and scales it, so a point
  // of the scan file names the canonical vertex at canonical_transform * point.
  const fs::path d = test::scratchDir("parts_scan_frame_" + std::to_string(getpid()));
  TriangleMesh scan = test::icosphere(3, 5.0);
  scan.vertices.col(0) *= 2.0;  // an ellipsoid, so that PCA's axes are defined
  scan.vertices.col(1) *= 1.4;
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (int64_t i = 0; i < scan.vertices.rows(); ++i)
    scan.vertices.row(i) = (turn * scan.vertices.row(i).transpose() + Eigen::Vector3d(30, -12, 4)).transpose();
  writePly(d / "scan.ply", scan, false);
  PrepareOptions o;
  o.lbo_eigenpairs = 8;
  o.show_progress = false;
  o.units = "cm";
  o.symmetry = false;
  prepareObject(d / "scan.ply", d / "bundle", o);
  const ObjectBundle bundle = ObjectBundle::open(d / "bundle");
  const TriangleMesh canonical = bundle.canonicalMesh();
  Eigen::Matrix4d t;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) t(r, c) = bundle.info()["canonical_transform"][r][c].get<double>();
  const std::vector<int64_t> picked = {3, 100, 500};
  json parts = json::array();
  for (int64_t v : picked) {
    const Eigen::Vector3d p = scan.vertices.row(v);
    parts.push_back({{"name", "p" + std::to_string(v)}, {"seed_points", {{p.x(), p.y(), p.z()}}}, {"geodesic_radius_m", 0.01}});
  }
  writeFileAtomic(d / "parts.json", json({{"version", 1}, {"frame", "scan"}, {"parts", parts}}).dump());
  const PartSet set = readPartSet(d / "parts.json", bundle);
  ASSERT_EQ(set.parts.size(), picked.size());
  const auto geo = bundle.geodesics();
  for (size_t i = 0; i < picked.size(); ++i) {
    const Eigen::Vector3d p = scan.vertices.row(picked[i]);
    const Eigen::Vector3d expected = (t * p.homogeneous()).head<3>();
    ASSERT_EQ(set.parts[i].seed_vertices.size(), 1u);
    const Eigen::Vector3d got = canonical.vertices.row(set.parts[i].seed_vertices[0]);
    EXPECT_LT((got - expected).norm(), 1e-6) << "scan vertex " << picked[i];
    EXPECT_EQ(set.parts[i].vertices, geodesicBall(*geo, set.parts[i].seed_vertices, 0.01));
  }
  // Without a bundle the file cannot be resolved, and says so; a malformed point names its field.
  const json doc = readJsonFile(d / "parts.json");
  try {
    parsePartSet(doc, "parts.json", bundle.vertexCount());
    ADD_FAILURE() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame"), std::string::npos) << e.what();
  }
  json bad = doc;
  bad["parts"][0]["seed_points"] = {{1, 2}};
  writeFileAtomic(d / "bad.json", bad.dump());
  try {
    readPartSet(d / "bad.json", bundle);
    ADD_FAILURE() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("parts[0].seed_points"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace canomap
