// COCO records with DensePose CSE's fields (dp_x, dp_y, dp_vertex, ref_model), as canomap's
// generator writes them and detectron2 reads them. The rules they must follow live here, once:
// `canomap annotate --check` and `canomap train` both read records through these functions.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace canomap {

struct CocoImage {
  int64_t id = 0;
  std::string file_name;
  int width = 0, height = 0;
};

struct CseAnnotation {
  int64_t id = 0, image_id = 0;
  int category_id = 0;
  int gt_id = 0;  // canomap's instance index in the frame (0 when absent)
  bool iscrowd = false, ignore = false;
  double bbox[4] = {0, 0, 0, 0};  // [x, y, w, h], pixel-corner coordinates
  std::string ref_model;          // empty for a plain COCO record
  // Keypoints relative to the box: x_img = x + dp_x * w / 256 (continuous coordinates).
  std::vector<float> dp_x, dp_y;
  std::vector<int32_t> dp_vertex;
};

// The field name used in errors: "images[id 3].width", "annotations[id 7].dp_x".
std::string cocoField(const char* array, const nlohmann::json& record, const std::string& key);

// images[]: id (integer), file_name (string), width and height (positive integers).
CocoImage parseCocoImage(const nlohmann::json& record, const std::filesystem::path& file);

// annotations[]: id, image_id, category_id integers; bbox four numbers with w, h > 0 inside the
// image of `width` x `height` (half a pixel of slack); iscrowd 0/1, ignore a boolean (or 0/1);
// with `require_cse` or when any CSE field is present, every one of them: dp_x and dp_y numbers
// in [0, 256) and dp_vertex integers in [0, vertex_count(ref_model)) of equal lengths. The
// segmentation is not read here (its forms are the reader's business). InputError naming the
// file and the field for anything else, including a field of the wrong type.
CseAnnotation parseCseAnnotation(const nlohmann::json& record, const std::filesystem::path& file, int width, int height, bool require_cse,
                                 const std::function<int64_t(const std::string& ref_model)>& vertex_count);

}  // namespace canomap
