#include "frames.hpp"

#include <algorithm>
#include <charconv>
#include <opencv2/imgcodecs.hpp>

#include "canomap/annotator/annotate.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/json_fields.hpp"

namespace canomap::inference {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool parseInt(const std::string& s, int& out) {
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

fs::path existingImage(const fs::path& dir, const std::string& stem) {
  for (const char* ext : {".png", ".jpg", ".jpeg", ".tif", ".exr"}) {
    const fs::path p = dir / (stem + ext);
    if (fs::exists(p)) return p;
  }
  return {};
}

// A BOP scene_camera.json entry: cam_K (row-major 3x3) and depth_scale.
void readBopCamera(JsonFields entry, CameraIntrinsics& cam, double& depth_scale) {
  const std::vector<double> K = entry.numbers("cam_K", 9);
  cam.fx = K[0], cam.cx = K[2], cam.fy = K[4], cam.cy = K[5];
  if (!(cam.fx > 0 && cam.fy > 0)) entry.fail("cam_K", "focal lengths must be positive");
  depth_scale = entry.number("depth_scale", 1.0, 1e-9);
}

}  // namespace

std::vector<FrameRef> listSplitFrames(const fs::path& split_dir, const std::string& depth_source) {
  if (!fs::is_directory(split_dir)) throw InputError(split_dir, "", "no such folder");
  std::vector<fs::path> scenes;
  if (fs::exists(split_dir / "scene_camera.json")) {
    scenes.push_back(split_dir);
  } else {
    for (const auto& e : fs::directory_iterator(split_dir))
      if (e.is_directory() && fs::exists(e.path() / "scene_camera.json")) scenes.push_back(e.path());
    std::sort(scenes.begin(), scenes.end());
  }
  if (scenes.empty()) throw InputError(split_dir, "", "not a BOP split or scene folder (no scene_camera.json in it or its subfolders)");
  // The generator's Kinect-like depth lies in SCENE/canomap/depth_sensor/ (BOP's depth/ is exact).
  const fs::path depth_dir = depth_source == "sensor" ? fs::path("canomap") / "depth_sensor" : fs::path("depth");
  std::vector<FrameRef> frames;
  for (const fs::path& scene : scenes) {
    int scene_id = 0;
    if (!parseInt(scene.filename().string(), scene_id)) scene_id = 0;
    const fs::path cam_file = scene / "scene_camera.json";
    const json cams = readJsonFile(cam_file);
    if (!cams.is_object()) throw InputError(cam_file, "", "expected an object keyed by image id");
    std::vector<std::pair<int, std::string>> ids;
    for (const auto& [key, value] : cams.items()) {
      int id = 0;
      if (!parseInt(key, id) || id < 0) throw InputError(cam_file, key, "image keys must be non-negative integers");
      ids.emplace_back(id, key);
    }
    std::sort(ids.begin(), ids.end());
    for (const auto& [id, key] : ids) {
      FrameRef f;
      f.scene_id = scene_id, f.im_id = id;
      readBopCamera(JsonFields(cams.at(key), cam_file, key), f.camera, f.depth_scale_mm);
      const std::string stem = imageStem(id);
      f.rgb = existingImage(scene / "rgb", stem);
      if (f.rgb.empty()) f.rgb = scene / "rgb" / (stem + ".png");  // reported when read
      if (depth_source != "none") {
        f.depth = existingImage(scene / depth_dir, stem);
        if (f.depth.empty()) f.depth = scene / depth_dir / (stem + ".png");
      }
      f.name = imageStem(scene_id) + "_" + stem;
      frames.push_back(f);
    }
  }
  return frames;
}

FrameRef singleFrame(const fs::path& rgb, const fs::path& depth, const std::string& intrinsics, int image_id, double depth_scale_mm) {
  FrameRef f;
  f.rgb = rgb;
  f.depth = depth;
  f.depth_scale_mm = depth_scale_mm;
  f.name = rgb.stem().string();
  int stem_id = -1;
  if (!parseInt(rgb.stem().string(), stem_id)) stem_id = -1;
  f.im_id = image_id >= 0 ? image_id : std::max(0, stem_id);
  if (intrinsics.empty()) throw InputError(rgb, "intrinsics", "missing: give --intrinsics fx,fy,cx,cy, a camera.json or a scene_camera.json");
  if (fs::exists(intrinsics)) {
    const fs::path file = intrinsics;
    const json j = readJsonFile(file);
    if (j.contains("fx")) {  // BOP camera.json (also canomap's)
      JsonFields c(j, file);
      f.camera.fx = c.number("fx"), f.camera.fy = c.number("fy"), f.camera.cx = c.number("cx"), f.camera.cy = c.number("cy");
      if (c.has("depth_scale") && depth_scale_mm == 1.0) f.depth_scale_mm = c.number("depth_scale");
    } else {  // scene_camera.json
      const int id = image_id >= 0 ? image_id : stem_id;
      if (id < 0) throw InputError(file, "", "which image? its file name is not an image id: give --image-id");
      if (!j.is_object() || !j.contains(std::to_string(id))) throw InputError(file, std::to_string(id), "no entry for image " + std::to_string(id));
      double scale = 1.0;
      readBopCamera(JsonFields(j.at(std::to_string(id)), file, std::to_string(id)), f.camera, scale);
      if (depth_scale_mm == 1.0) f.depth_scale_mm = scale;
    }
  } else {
    std::vector<double> v;
    std::string token;
    for (size_t i = 0; i <= intrinsics.size(); ++i) {
      if (i < intrinsics.size() && intrinsics[i] != ',') {
        token += intrinsics[i];
        continue;
      }
      size_t used = 0;
      double x = 0;
      try {
        x = std::stod(token, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (token.empty() || used != token.size()) throw InputError("", "--intrinsics", "expected fx,fy,cx,cy or a JSON file, got '" + intrinsics + "'");
      v.push_back(x);
      token.clear();
    }
    if (v.size() != 4) throw InputError("", "--intrinsics", "expected four numbers fx,fy,cx,cy, got '" + intrinsics + "'");
    f.camera.fx = v[0], f.camera.fy = v[1], f.camera.cx = v[2], f.camera.cy = v[3];
    if (!(f.camera.fx > 0 && f.camera.fy > 0)) throw InputError("", "--intrinsics", "focal lengths must be positive");
  }
  return f;
}

Frame loadFrame(const FrameRef& ref) {
  Frame frame;
  if (!fs::exists(ref.rgb)) throw InputError(ref.rgb, "", "no such image");
  frame.bgr = cv::imread(ref.rgb.string(), cv::IMREAD_COLOR);
  if (frame.bgr.empty()) throw InputError(ref.rgb, "", "cannot decode the image");
  frame.camera = ref.camera;
  frame.camera.width = frame.bgr.cols, frame.camera.height = frame.bgr.rows;
  if (!ref.depth.empty()) {
    if (!fs::exists(ref.depth)) throw InputError(ref.depth, "", "no such depth image");
    const std::string ext = ref.depth.extension().string();
    if (ext == ".exr") {
      frame.depth_m = readImageChannel(ref.depth, 0);  // metres
    } else {
      const Plane<uint16_t> d = readPng16(ref.depth);
      frame.depth_m = Plane<float>(d.width, d.height, 0.f);
      for (size_t i = 0; i < d.pixels.size(); ++i) frame.depth_m.pixels[i] = float(d.pixels[i] * ref.depth_scale_mm * 1e-3);
    }
    if (frame.depth_m.width != frame.bgr.cols || frame.depth_m.height != frame.bgr.rows)
      throw InputError(ref.depth, "", "depth is " + std::to_string(frame.depth_m.width) + "x" + std::to_string(frame.depth_m.height) +
                                          " but the colour image " + ref.rgb.filename().string() + " is " + std::to_string(frame.bgr.cols) + "x" +
                                          std::to_string(frame.bgr.rows));
  }
  return frame;
}

}  // namespace canomap::inference
