// Rendered frames against their annotations: Blender's own Z and object-index passes vs the
// Embree ray cast, and the round trip pixel -> vertex -> projection. Runs the real pipeline
// (canomap prepare + canomap generate with headless Blender) at a small size.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>

#include "canomap/annotator/annotate.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/npy.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

namespace fs = std::filesystem;

// The data come from the ctest fixture tests/generator/make_agreement_data.sh.
class BlenderAgreement : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = CANOMAP_AGREEMENT_DIR;
    ASSERT_TRUE(fs::exists(dir_ / "data" / "canomap" / "objects.json")) << "run the fixture test generator.agreement_data first";
  }
  static fs::path dir_;
};
fs::path BlenderAgreement::dir_;

TEST_F(BlenderAgreement, DepthMatchesBlendersZPassAndMasksMatchItsIndexPass) {
  const fs::path data = dir_ / "data", scene = data / "train_pbr" / "000000";
  const DatasetModels models = loadDatasetModels(data);
  int64_t interior = 0, within_1mm = 0, inter = 0, uni = 0, deformed_frames = 0;
  double worst_iou = 1.0;
  std::vector<double> errors;
  for (int im = 0; im < 6; ++im) {
    const std::string stem = imageStem(im);
    const FrameSpec spec = readFrameSpec(scene / "canomap" / "specs" / (stem + ".json"));
    for (const auto& inst : spec.instances) deformed_frames += inst.target && inst.deformation.active();
    const Plane<float> blender_z = readImageChannel(scene / "canomap" / "depth" / (stem + ".exr"));
    const Plane<float> blender_index = readImageChannel(scene / "canomap" / "index" / (stem + ".exr"));
    const Plane<uint8_t> visib = readPngGray(scene / "mask_visib" / (stem + "_000000.png"));
    const FrameScene frame = buildFrameScene(scene, spec, models, 2);
    const PixelHits hits = frame.caster->cast(spec.camera, spec.T_world_cam, PixelRect::image(spec.camera));
    const int target = frame.targets.at(0).mesh;
    int64_t i_frame = 0, u_frame = 0;
    for (int y = 0; y < visib.height; ++y)
      for (int x = 0; x < visib.width; ++x) {
        const bool ours = visib.at(x, y) != 0, theirs = std::lround(blender_index.at(x, y)) == 1;
        i_frame += ours && theirs;
        u_frame += ours || theirs;
        // Interior object pixels: the whole 3x3 neighbourhood sees the target.
        if (x == 0 || y == 0 || x + 1 == visib.width || y + 1 == visib.height) continue;
        bool inside = true;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) inside = inside && hits.mesh[hits.index(x + dx, y + dy)] == target;
        if (!inside) continue;
        const double e = std::abs(double(blender_z.at(x, y)) - double(hits.depth[hits.index(x, y)]));
        errors.push_back(e);
        ++interior;
        within_1mm += e <= 1e-3;
      }
    inter += i_frame, uni += u_frame;
    if (u_frame) worst_iou = std::min(worst_iou, double(i_frame) / double(u_frame));
  }
  ASSERT_GT(uni, 0);
  ASSERT_GT(interior, 1000);
  EXPECT_GT(deformed_frames, 0) << "the scene deforms half the frames: some must be deformed";
  std::sort(errors.begin(), errors.end());
  const double iou = double(inter) / double(uni), fraction = double(within_1mm) / double(interior);
  std::printf("depth vs Blender Z: %lld interior pixels, %.3f%% within 1 mm, median %.3g m, p99.5 %.3g m (%lld deformed instances)\n",
              (long long)interior, 100 * fraction, errors[errors.size() / 2], errors[size_t(0.995 * double(errors.size() - 1))],
              (long long)deformed_frames);
  std::printf("mask_visib vs Blender IndexOB: IoU %.4f over 6 frames (worst frame %.4f)\n", iou, worst_iou);
  EXPECT_GE(fraction, 0.995);
  EXPECT_GE(iou, 0.99);
}

// The round trip pixel -> label -> projection with K and the (deformed) pose: every keypoint's
// vertex lands on the keypoint, and every object pixel's ray-cast surface point on its pixel.
TEST_F(BlenderAgreement, KeypointsAndPixelsProjectBackOntoThemselves) {
  const fs::path data = dir_ / "data", scene = data / "train_pbr" / "000000";
  const DatasetModels models = loadDatasetModels(data);
  const nlohmann::json coco = readJsonFile(scene / "scene_gt_coco.json");
  std::vector<double> vertex_px;
  double worst_surface_px = 0;
  int64_t pixels = 0;
  for (const auto& ann : coco.at("annotations")) {
    const std::string stem = imageStem(ann.at("image_id").get<int>());
    const FrameSpec spec = readFrameSpec(scene / "canomap" / "specs" / (stem + ".json"));
    const FrameScene frame = buildFrameScene(scene, spec, models, 2);
    const FrameScene::Target& t = frame.targets.at(ann.at("gt_id").get<size_t>());
    const Pose T_cam_obj = spec.T_world_cam.inverse() * t.T_world_obj;
    // Canonical vertex -> a render vertex with it (the duck's canonical mesh is its welded render mesh).
    std::map<int32_t, int32_t> render_of;
    for (size_t r = 0; r < t.object->render_to_canonical.size(); ++r) render_of.emplace(t.object->render_to_canonical[r], int32_t(r));
    const auto& box = ann.at("bbox");
    ASSERT_EQ(ann.at("dp_x").size(), 100u);
    for (size_t k = 0; k < ann.at("dp_x").size(); ++k) {
      const double u = ann["dp_x"][k].get<double>() / 256.0 * box[2].get<double>() + box[0].get<double>() - 0.5;
      const double v = ann["dp_y"][k].get<double>() / 256.0 * box[3].get<double>() + box[1].get<double>() - 0.5;
      const Eigen::Vector3d q = t.vertices.row(render_of.at(ann["dp_vertex"][k].get<int32_t>())).transpose();
      vertex_px.push_back((spec.camera.project(T_cam_obj * q) - Eigen::Vector2d(u, v)).norm());
    }
    const PixelHits hits = frame.caster->cast(spec.camera, spec.T_world_cam, PixelRect::image(spec.camera));
    for (int py = 0; py < spec.camera.height; ++py)
      for (int px = 0; px < spec.camera.width; ++px) {
        const size_t h = hits.index(px, py);
        if (hits.mesh[h] != t.mesh) continue;
        const auto f = t.object->render.faces.row(hits.triangle[h]);
        const Eigen::Vector3d p = (1 - hits.u[h] - hits.v[h]) * t.vertices.row(f(0)).transpose() +
                                  hits.u[h] * t.vertices.row(f(1)).transpose() + hits.v[h] * t.vertices.row(f(2)).transpose();
        worst_surface_px = std::max(worst_surface_px, (spec.camera.project(T_cam_obj * p) - Eigen::Vector2d(px, py)).norm());
        ++pixels;
      }
  }
  ASSERT_GT(vertex_px.size(), 300u);
  std::sort(vertex_px.begin(), vertex_px.end());
  std::printf("round trip: %zu keypoint vertices, worst %.2e px (median %.2e); %lld object pixels' surface points, worst %.2e px\n",
              vertex_px.size(), vertex_px.back(), vertex_px[vertex_px.size() / 2], (long long)pixels, worst_surface_px);
  EXPECT_LT(vertex_px.back(), 0.5);
  EXPECT_LT(worst_surface_px, 0.01);
}

}  // namespace
}  // namespace canomap
