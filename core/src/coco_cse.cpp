#include "canomap/core/coco_cse.hpp"

#include <cmath>
#include <limits>

#include "canomap/core/error.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;

std::string cocoField(const char* array, const json& record, const std::string& key) {
  std::string id = "?";
  if (record.is_object() && record.contains("id") && record.at("id").is_number_integer()) id = std::to_string(record.at("id").get<int64_t>());
  return std::string(array) + "[id " + id + "]" + (key.empty() ? "" : "." + key);
}

namespace {

struct Reader {
  const json& r;
  const fs::path& file;
  const char* array;
  [[noreturn]] void fail(const std::string& key, const std::string& why) const { throw InputError(file, cocoField(array, r, key), why); }
  const json& need(const std::string& key) const {
    if (!r.contains(key)) fail(key, "missing");
    return r.at(key);
  }
  int64_t integer(const std::string& key, int64_t lo = std::numeric_limits<int64_t>::min(), int64_t hi = std::numeric_limits<int64_t>::max()) const {
    const json& v = need(key);
    if (!v.is_number_integer()) fail(key, "expected an integer, got " + v.dump().substr(0, 40));
    const int64_t x = v.get<int64_t>();
    if (x < lo || x > hi) fail(key, std::to_string(x) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return x;
  }
  bool flag(const std::string& key) const {
    if (!r.contains(key)) return false;
    const json& v = r.at(key);
    if (v.is_boolean()) return v.get<bool>();
    if (v.is_number_integer() && (v.get<int64_t>() == 0 || v.get<int64_t>() == 1)) return v.get<int64_t>() == 1;
    fail(key, "expected true/false or 0/1, got " + v.dump().substr(0, 40));
  }
  const json& array_of(const std::string& key) const {
    const json& v = need(key);
    if (!v.is_array()) fail(key, "expected an array, got " + v.dump().substr(0, 40));
    return v;
  }
};

}  // namespace

CocoImage parseCocoImage(const json& record, const fs::path& file) {
  if (!record.is_object()) throw InputError(file, "images[]", "expected an object, got " + record.dump().substr(0, 40));
  const Reader in{record, file, "images"};
  CocoImage im;
  im.id = in.integer("id");
  const json& name = in.need("file_name");
  if (!name.is_string() || name.get<std::string>().empty()) in.fail("file_name", "expected a file name");
  im.file_name = name.get<std::string>();
  im.width = int(in.integer("width", 1, 1 << 16));
  im.height = int(in.integer("height", 1, 1 << 16));
  return im;
}

CseAnnotation parseCseAnnotation(const json& record, const fs::path& file, int width, int height, bool require_cse,
                                 const std::function<int64_t(const std::string&)>& vertex_count) {
  if (!record.is_object()) throw InputError(file, "annotations[]", "expected an object, got " + record.dump().substr(0, 40));
  const Reader in{record, file, "annotations"};
  CseAnnotation a;
  a.id = in.integer("id");
  a.image_id = in.integer("image_id");
  a.category_id = int(in.integer("category_id", 0, std::numeric_limits<int>::max()));
  a.iscrowd = in.flag("iscrowd");
  a.ignore = in.flag("ignore");
  if (record.contains("gt_id")) a.gt_id = int(in.integer("gt_id", 0, std::numeric_limits<int>::max()));
  const json& box = in.array_of("bbox");
  if (box.size() != 4) in.fail("bbox", "expected [x, y, w, h]");
  for (int k = 0; k < 4; ++k) {
    if (!box[size_t(k)].is_number() || !std::isfinite(box[size_t(k)].get<double>())) in.fail("bbox", "expected four finite numbers");
    a.bbox[k] = box[size_t(k)].get<double>();
  }
  if (!(a.bbox[2] > 0 && a.bbox[3] > 0)) in.fail("bbox", "width and height must be positive");
  if (a.bbox[0] < -0.5 || a.bbox[1] < -0.5 || a.bbox[0] + a.bbox[2] > width + 0.5 || a.bbox[1] + a.bbox[3] > height + 0.5)
    in.fail("bbox", "lies outside the " + std::to_string(width) + "x" + std::to_string(height) + " image");

  const bool any_cse = record.contains("dp_x") || record.contains("dp_y") || record.contains("dp_vertex") || record.contains("ref_model");
  if (!require_cse && !any_cse) return a;
  const json& ref = in.need("ref_model");
  if (!ref.is_string() || ref.get<std::string>().empty()) in.fail("ref_model", "expected a mesh name");
  a.ref_model = ref.get<std::string>();
  const int64_t vertices = vertex_count(a.ref_model);
  if (vertices <= 0) in.fail("ref_model", "unknown mesh " + a.ref_model + " (pass --bundle " + a.ref_model + "=OBJ/)");
  const json &dx = in.array_of("dp_x"), &dy = in.array_of("dp_y"), &dv = in.array_of("dp_vertex");
  if (dx.size() != dy.size() || dx.size() != dv.size()) in.fail("dp_x", "dp_x, dp_y and dp_vertex differ in length");
  for (size_t k = 0; k < dx.size(); ++k) {
    for (const auto& [key, v] : {std::pair<const char*, const json*>{"dp_x", &dx[k]}, {"dp_y", &dy[k]}}) {
      if (!v->is_number()) in.fail(key, "entry " + std::to_string(k) + " is not a number");
      const double x = v->get<double>();
      if (!(x >= 0 && x < 256)) in.fail(key, "entry " + std::to_string(k) + " = " + v->dump() + " is outside [0, 256)");
    }
    if (!dv[k].is_number_integer()) in.fail("dp_vertex", "entry " + std::to_string(k) + " is not an integer");
    const int64_t v = dv[k].get<int64_t>();
    if (v < 0 || v >= vertices) in.fail("dp_vertex", "vertex id " + std::to_string(v) + " out of range for " + a.ref_model + " (" + std::to_string(vertices) + " vertices)");
    a.dp_x.push_back(dx[k].get<float>());
    a.dp_y.push_back(dy[k].get<float>());
    a.dp_vertex.push_back(int32_t(v));
  }
  return a;
}

}  // namespace canomap
