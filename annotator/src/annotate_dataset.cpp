// Whole-dataset passes: re-annotating every frame, and validating a dataset's files.
#include <algorithm>
#include <charconv>
#include <cstdio>
#include <set>

#include "canomap/annotator/annotate.hpp"
#include "canomap/core/coco_cse.hpp"
#include "canomap/core/coco_rle.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/progress.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::vector<fs::path> sceneDirs(const fs::path& data_dir, const std::string& split) {
  const fs::path dir = data_dir / split;
  if (!fs::is_directory(dir)) throw InputError(dir, "", "no such split folder");
  std::vector<fs::path> scenes;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename().string().size() == 6) scenes.push_back(e.path());
  std::sort(scenes.begin(), scenes.end());
  return scenes;
}

std::vector<std::string> stemsIn(const fs::path& dir, const std::string& ext) {
  std::vector<std::string> stems;
  if (!fs::is_directory(dir)) return stems;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name[0] != '.' && e.path().extension() == ext) stems.push_back(e.path().stem().string());
  }
  std::sort(stems.begin(), stems.end());
  return stems;
}

fs::path rgbFile(const fs::path& scene, const std::string& stem) {
  const fs::path jpg = scene / "rgb" / (stem + ".jpg");
  return fs::exists(jpg) ? jpg : scene / "rgb" / (stem + ".png");
}

}  // namespace

DatasetReport annotateDataset(const fs::path& data_dir, const std::string& split, const AnnotateOptions& options, bool quiet,
                              const BundleLocations& locations) {
  const DatasetModels models = loadDatasetModels(data_dir, locations);
  DatasetReport report;
  const std::vector<fs::path> scenes = sceneDirs(data_dir, split);
  int64_t total = 0;
  for (const auto& s : scenes) total += int64_t(stemsIn(s / "rgb", ".png").size() + stemsIn(s / "rgb", ".jpg").size());
  ProgressBar bar("annotate", total, "frames", !quiet);
  for (const fs::path& scene : scenes) {
    std::set<std::string> stems;
    for (const auto& st : stemsIn(scene / "rgb", ".png")) stems.insert(st);
    for (const auto& st : stemsIn(scene / "rgb", ".jpg")) stems.insert(st);
    for (const std::string& stem : stems) {
      throwIfInterrupted();
      ++report.frames;
      try {
        const fs::path spec_file = scene / "canomap" / "specs" / (stem + ".json");
        if (!fs::exists(spec_file)) throw InputError(spec_file, "", "missing: " + rgbFile(scene, stem).string() + " has no frame spec");
        const FrameSpec spec = readFrameSpec(spec_file);
        if (imageStem(spec.im_id) != stem) throw InputError(spec_file, "im_id", "is " + std::to_string(spec.im_id) + ", the file is " + stem);
        const RgbImage rgb = readPng(rgbFile(scene, stem));  // a truncated image fails here, naming itself
        if (rgb.width != spec.camera.width || rgb.height != spec.camera.height)
          throw InputError(rgbFile(scene, stem), "", "is " + std::to_string(rgb.width) + "x" + std::to_string(rgb.height) + ", the spec says " +
                                                         std::to_string(spec.camera.width) + "x" + std::to_string(spec.camera.height));
        annotateFrame(scene, spec, models, options);
      } catch (const Interrupted&) {
        throw;
      } catch (const InputError& e) {
        ++report.failed;
        report.errors.push_back(e.file().string() + (e.field().empty() ? "" : ": " + e.field()) + ": " + e.what());
        fs::remove(scene / "canomap" / "annotations" / (stem + ".json"));  // a bad frame is not left looking annotated
      } catch (const std::exception& e) {
        ++report.failed;
        report.errors.push_back((scene / "rgb" / stem).string() + ": " + e.what());
        fs::remove(scene / "canomap" / "annotations" / (stem + ".json"));
      }
      bar.advance();
    }
    assembleScene(scene, models);
  }
  bar.finish();
  return report;
}

DatasetReport checkDataset(const fs::path& data_dir, const std::string& split, bool quiet, const BundleLocations& locations) {
  const DatasetModels models = loadDatasetModels(data_dir, locations);
  DatasetReport report;
  auto problem = [&](const fs::path& file, const std::string& what) {
    report.errors.push_back(file.string() + ": " + what);
  };
  for (const char* f : {"camera.json", "models/models_info.json"})
    try {
      readJsonFile(data_dir / f);
    } catch (const std::exception& e) {
      problem(data_dir / f, e.what());
    }
  for (const auto& o : models.objects)
    if (!fs::exists(data_dir / "models" / ("obj_" + imageStem(o.obj_id) + ".ply"))) problem(data_dir / "models", "missing model of obj_id " + std::to_string(o.obj_id));

  for (const fs::path& scene : sceneDirs(data_dir, split)) {
    json gt, cam, info, coco;
    try {
      gt = readJsonFile(scene / "scene_gt.json");
      cam = readJsonFile(scene / "scene_camera.json");
      info = readJsonFile(scene / "scene_gt_info.json");
      coco = readJsonFile(scene / "scene_gt_coco.json");
    } catch (const std::exception& e) {
      problem(scene, e.what());
      ++report.failed;
      continue;
    }
    std::map<int, std::vector<json>> coco_by_image;
    std::set<int> coco_images;
    try {
      for (const json& im : coco.at("images")) coco_images.insert(im.at("id").get<int>());
      std::set<int64_t> ann_ids;
      for (const json& a : coco.at("annotations")) {
        coco_by_image[a.at("image_id").get<int>()].push_back(a);
        if (!ann_ids.insert(a.at("id").get<int64_t>()).second) problem(scene / "scene_gt_coco.json", "duplicate annotation id " + a.at("id").dump());
      }
    } catch (const json::exception& e) {
      problem(scene / "scene_gt_coco.json", std::string("malformed: ") + e.what());
      ++report.failed;
      continue;
    }
    if (!gt.is_object() || !info.is_object() || !cam.is_object()) {
      problem(scene, "scene_gt.json, scene_gt_info.json and scene_camera.json must be objects keyed by image id");
      ++report.failed;
      continue;
    }
    for (auto it = gt.begin(); it != gt.end(); ++it) {
      ++report.frames;
      const size_t errors_before = report.errors.size();
      const std::string key = it.key();
      int im_id = -1;
      const auto [end, ec] = std::from_chars(key.data(), key.data() + key.size(), im_id);
      if (ec != std::errc() || end != key.data() + key.size() || im_id < 0 || !it.value().is_array()) {
        problem(scene / "scene_gt.json", "image key '" + key + "': expected a non-negative integer id with an array of instances");
        ++report.failed;
        continue;
      }
      const std::string stem = imageStem(im_id);
      if (!cam.contains(key)) problem(scene / "scene_camera.json", "no entry for image " + key);
      // scene_gt_info's entry must have one record per instance, each with the fields checked below.
      bool info_ok = info.contains(key) && info.at(key).is_array() && info.at(key).size() == it.value().size();
      for (size_t g = 0; info_ok && g < it.value().size(); ++g) {
        const json& gi = info.at(key).at(g);
        info_ok = gi.is_object() && gi.contains("px_count_visib") && gi.at("px_count_visib").is_number_integer() && gi.contains("bbox_visib");
      }
      if (!info_ok) problem(scene / "scene_gt_info.json", "entry for image " + key + " missing, of the wrong length or without px_count_visib/bbox_visib");
      if (!coco_images.count(im_id)) problem(scene / "scene_gt_coco.json", "no image record for " + key);
      int W = 0, H = 0;
      try {
        const RgbImage rgb = readPng(rgbFile(scene, stem));
        W = rgb.width, H = rgb.height;
        const Plane<uint16_t> depth = readPng16(scene / "depth" / (stem + ".png"));
        if (depth.width != W || depth.height != H) problem(scene / "depth" / (stem + ".png"), "size differs from the RGB image");
      } catch (const InputError& e) {
        problem(e.file(), e.what());
        ++report.failed;
        continue;
      }
      Plane<uint32_t> vertex;
      Plane<uint8_t> instance;
      try {
        vertex = readExrUint(scene / "canomap" / "vertex" / (stem + ".exr"));
        instance = readPngGray(scene / "canomap" / "instance" / (stem + ".png"));
      } catch (const InputError& e) {
        problem(e.file(), e.what());
      }
      if (!vertex.pixels.empty() && (vertex.width != W || vertex.height != H)) {
        problem(scene / "canomap" / "vertex" / (stem + ".exr"), "size differs from the RGB image");
        vertex = Plane<uint32_t>();
      }
      if (!instance.pixels.empty() && (instance.width != W || instance.height != H)) {
        problem(scene / "canomap" / "instance" / (stem + ".png"), "size differs from the RGB image");
        instance = Plane<uint8_t>();
      }
      const std::vector<json>& anns = coco_by_image[im_id];
      for (size_t g = 0; g < it.value().size(); ++g) {
        const json& entry = it.value()[g];
        if (!entry.is_object() || !entry.contains("obj_id") || !entry.at("obj_id").is_number_integer()) {
          problem(scene / "scene_gt.json", "image " + key + " gt " + std::to_string(g) + ": obj_id missing or not an integer");
          continue;
        }
        const int obj_id = entry.at("obj_id").get<int>();
        const DatasetObject* obj = nullptr;
        try {
          obj = &models.object(obj_id);
        } catch (const Error&) {
          problem(scene / "scene_gt.json", "image " + key + " gt " + std::to_string(g) + ": unknown obj_id " + std::to_string(obj_id));
          continue;
        }
        const std::string mask_name = stem + "_" + imageStem(int(g)) + ".png";
        Plane<uint8_t> mask, visib;
        try {
          mask = readPngGray(scene / "mask" / mask_name);
          visib = readPngGray(scene / "mask_visib" / mask_name);
        } catch (const InputError& e) {
          problem(e.file(), e.what());
          continue;
        }
        if (mask.width != W || mask.height != H || visib.width != W || visib.height != H) {
          problem(scene / (mask.width != W || mask.height != H ? "mask" : "mask_visib") / mask_name, "size differs from the RGB image (" + std::to_string(W) + "x" + std::to_string(H) + ")");
          continue;
        }
        int64_t count = 0, outside = 0, wrong_vertex = 0, wrong_instance = 0;
        int x0 = W, y0 = H, x1 = -1, y1 = -1;
        for (int y = 0; y < H; ++y)
          for (int x = 0; x < W; ++x) {
            if (!visib.at(x, y)) continue;
            ++count;
            x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
            if (!mask.at(x, y)) ++outside;
            if (instance.width == W && instance.at(x, y) != g + 1 && g < 253) ++wrong_instance;
            if (vertex.width == W && (vertex.at(x, y) == 0 || vertex.at(x, y) > uint64_t(obj->canonical_vertices))) ++wrong_vertex;
          }
        const std::string where = "image " + key + " gt " + std::to_string(g);
        if (info_ok) {
          const json& gi = info.at(key).at(g);
          if (gi.at("px_count_visib").get<int64_t>() != count) problem(scene / "scene_gt_info.json", where + ": px_count_visib differs from mask_visib");
          const json box = count ? json::array({x0, y0, x1 - x0, y1 - y0}) : json::array({-1, -1, -1, -1});
          if (gi.at("bbox_visib") != box) problem(scene / "scene_gt_info.json", where + ": bbox_visib " + gi.at("bbox_visib").dump() + " != mask's " + box.dump());
        }
        if (outside) problem(scene / "mask_visib" / mask_name, std::to_string(outside) + " visible pixels outside the full silhouette");
        if (wrong_instance) problem(scene / "canomap" / "instance" / (stem + ".png"), where + ": " + std::to_string(wrong_instance) + " pixels disagree with mask_visib");
        if (wrong_vertex) problem(scene / "canomap" / "vertex" / (stem + ".exr"), where + ": " + std::to_string(wrong_vertex) + " vertex ids missing or out of range");
        // The COCO record of this instance.
        const json* ann = nullptr;
        for (const json& a : anns)
          if (a.at("gt_id").get<size_t>() == g) ann = &a;
        if (!count) {
          if (ann) problem(scene / "scene_gt_coco.json", where + ": annotation for an invisible instance");
          continue;
        }
        if (!ann) {
          problem(scene / "scene_gt_coco.json", where + ": no annotation");
          continue;
        }
        try {
          if (ann->at("category_id").get<int>() != obj_id) problem(scene / "scene_gt_coco.json", where + ": category_id != obj_id");
          const json& seg = ann->at("segmentation");
          const auto m = decodeCocoRle(seg.at("counts").get<std::string>(), W, H);
          int64_t differ = 0;
          for (size_t i = 0; i < m.size(); ++i) differ += (m[i] != 0) != (visib.pixels[i] != 0);
          if (differ) problem(scene / "scene_gt_coco.json", where + ": RLE differs from mask_visib in " + std::to_string(differ) + " pixels");
          if (ann->at("area").get<int64_t>() != count) problem(scene / "scene_gt_coco.json", where + ": area != visible pixels");
          // The CSE fields by the rules `train` reads them with (core/coco_cse.hpp).
          const CseAnnotation cse = parseCseAnnotation(*ann, scene / "scene_gt_coco.json", W, H, /*require_cse=*/true, [&](const std::string& mesh) {
            return mesh == obj->name ? obj->canonical_vertices : int64_t(0);
          });
          if (cse.dp_x.empty()) problem(scene / "scene_gt_coco.json", where + ": no dp_x/dp_y/dp_vertex keypoints");
        } catch (const InputError& e) {
          report.errors.push_back(e.what());  // names the file and the field
        } catch (const std::exception& e) {
          problem(scene / "scene_gt_coco.json", where + ": " + e.what());
        }
      }
      if (report.errors.size() > errors_before) ++report.failed;
    }
  }
  if (!quiet) std::fprintf(stderr, "check: %d frames, %d with problems\n", report.frames, report.failed);
  return report;
}

}  // namespace canomap
