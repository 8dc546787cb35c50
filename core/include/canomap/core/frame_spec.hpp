// FrameSpec: everything one synthetic image needs, drawn by the generator from (dataset seed,
// frame index) alone. Blender renders it, the annotator ray-casts the same scene from it, and it is
// stored beside the image (DATA/SPLIT/SCENE/canomap/specs/IMID.json) so any frame can be
// re-rendered or re-annotated on its own. World frame: the table top is z = 0, z up, metres.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "canomap/core/camera.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap {

// The procedural patterns scenes/blender/worker.py can build.
const std::vector<std::string>& materialPatterns();  // plain, noise, checker, wave, voronoi, brick

// A procedural material (the table's and the clutter's): Blender builds it from these numbers.
struct MaterialSpec {
  std::string pattern = "plain";  // plain, noise, checker, wave, voronoi, brick
  Eigen::Vector3d color_a{0.5, 0.5, 0.5}, color_b{0.3, 0.3, 0.3};  // linear RGB
  double pattern_scale = 10.0;  // pattern repeats per metre
  double roughness = 0.5, metallic = 0.0;
};

struct LightSpec {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world, metres
  double power_w = 100.0;
  double radius_m = 0.1;  // soft shadows
  Eigen::Vector3d color{1, 1, 1};
};

// Non-rigid deformation of an instance, applied to its rest vertices in the object frame.
struct DeformationSpec {
  std::string kind = "none";  // none, bend, smooth
  // bend: the part of the object beyond the plane {p : n.(p - origin) = 0} is bent about an axis
  // lying in that plane, through `angle` radians, over an arc of radius `radius`.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitX(), toward = Eigen::Vector3d::UnitZ();
  double angle = 0.0, radius = 0.0;
  // smooth: a sum of `waves` random sinusoidal displacement fields of this amplitude (metres)
  // and wavelength (metres), drawn from `seed`.
  double amplitude = 0.0, wavelength = 0.0;
  int waves = 0;
  uint64_t seed = 0;
  bool active() const { return kind != "none"; }
};

struct InstanceSpec {
  bool target = true;   // a target object (annotated) or clutter
  int obj_id = 0;       // targets: BOP obj_id (1-based index into the dataset's objects)
  std::string model;    // targets: object name; clutter: clutter mesh name (DATA/canomap/clutter/NAME.ply)
  double scale = 1.0;   // clutter meshes are stored with unit diameter
  Pose T_world_obj = Pose::Identity();
  DeformationSpec deformation;
  MaterialSpec material;  // clutter only; targets use their own textures
};

struct FrameSpec {
  int64_t frame = 0;  // index in the dataset; scene folder = frame / frames_per_scene
  int scene_id = 0, im_id = 0;
  uint64_t seed = 0;  // the seed all of this frame's draws came from
  int cycles_seed = 0;
  CameraIntrinsics camera;
  Pose T_world_cam = Pose::Identity();
  std::string environment_map;  // an HDR file
  double environment_strength = 1.0, environment_rotation = 0.0;
  std::vector<LightSpec> lights;
  Eigen::Vector2d table_size{1.2, 0.8};
  MaterialSpec table_material;
  std::vector<InstanceSpec> instances;  // targets first; GT id = index among targets
  // Render settings (copied from the scene so a spec renders alone).
  int samples = 16, max_bounces = 4;
  double filter_width = 1.5;
  double clamp_direct = 2.0;    // Cycles' sample clamp on direct light (0: none)
  double clamp_indirect = 1.0;  // Cycles' sample clamp on indirect light (0: none): no fireflies
  double filter_glossy = 1.0;   // Cycles' filter glossy (blurs sharp caustic paths)
  bool caustics = false;        // reflective and refractive caustics (the main source of fireflies)

  int targetCount() const;
};

// The table top of a frame: the rectangle z = 0 of table_size centred at the origin, as two
// triangles (0, 1, 2), (0, 2, 3) -- the same two Blender renders (scenes/blender/worker.py).
TriangleMesh tableMesh(const FrameSpec& spec);

nlohmann::json toJson(const FrameSpec& spec);
// Throws InputError naming `file` and the field when `j` is not a valid spec.
FrameSpec frameSpecFromJson(const nlohmann::json& j, const std::filesystem::path& file);
FrameSpec readFrameSpec(const std::filesystem::path& file);
void writeFrameSpec(const std::filesystem::path& file, const FrameSpec& spec);  // atomic

// Row-major 4x4 <-> Pose, for JSON.
std::vector<double> poseToRowMajor(const Pose& T);
Pose poseFromRowMajor(const std::vector<double>& m);
// The same as a nested 4x4 array (infer's poses files): rows of 4 numbers. Reading throws
// InputError(file, field) unless `j` is 4 arrays of 4 numbers.
nlohmann::json poseToJson4x4(const Pose& T);
Pose poseFromJson4x4(const nlohmann::json& j, const std::filesystem::path& file, const std::string& field);

}  // namespace canomap
