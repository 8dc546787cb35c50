#include "dataset.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "canomap/core/bundle.hpp"
#include "canomap/core/coco_cse.hpp"
#include "canomap/core/coco_rle.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/kdtree.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/mesh_io.hpp"
#include "canomap/core/sensor_noise.hpp"

namespace canomap::trainer {

namespace fs = std::filesystem;
using nlohmann::json;

uint64_t mixSeed(uint64_t a, uint64_t b) {
  uint64_t x = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

void ObjectData::geodesicRow(int32_t a, float* out) const { geodesics->row(a, out); }

void ObjectData::geodesicRow(int32_t a, const int64_t* columns, int64_t n, float* out) const { geodesics->row(a, columns, n, out); }

float ObjectData::geodesic(int32_t a, int32_t b) const { return geodesics->at(a, b); }

std::shared_ptr<ObjectData> loadObjectData(const fs::path& bundle) {
  auto o = std::make_shared<ObjectData>();
  const ObjectBundle b = ObjectBundle::open(bundle);
  o->name = b.name();
  o->bundle = b.dir();
  o->diameter_m = b.diameterM();
  o->vertices = b.vertexCount();
  o->phi = b.lboBasis(&o->K);
  o->symmetry = b.symmetry();
  o->geodesics = b.geodesics();
  const TriangleMesh canonical = b.canonicalMesh();
  o->canonical = canonical.vertices;
  o->faces = canonical.faces;
  if (!o->symmetry.empty()) {
    const int axis = b.mirrorAxis();
    const double centre = b.mirrorOffset();
    const PointKdTree tree(o->canonical);
    o->flip_map.resize(size_t(o->vertices));
    double residual = 0;
    for (int64_t i = 0; i < o->vertices; ++i) {
      Eigen::Vector3d r = o->canonical.row(i).transpose();
      r[axis] = 2 * centre - r[axis];
      double d2 = 0;
      o->flip_map[size_t(i)] = tree.nearest(r, &d2);
      residual += std::sqrt(d2);
    }
    o->flip_residual = residual / double(std::max<int64_t>(1, o->vertices)) / o->diameter_m;
  }
  return o;
}

int TrainingSet::objectIndex(const std::string& name) const {
  for (size_t i = 0; i < objects.size(); ++i)
    if (objects[i]->name == name) return int(i);
  return -1;
}

std::vector<uint8_t> rasterizePolygons(const std::vector<std::vector<double>>& polygons, int width, int height) {
  // Per polygon, the even-odd rule along each row of pixel centres (y + 0.5 in COCO's corner
  // coordinates); an instance's polygons are unioned, as pycocotools merges them.
  std::vector<uint8_t> mask(size_t(width) * size_t(height), 0);
  std::vector<double> crossings;
  for (const auto& p : polygons) {
    const size_t n = p.size() / 2;
    for (int y = 0; y < height; ++y) {
      const double cy = y + 0.5;
      crossings.clear();
      for (size_t i = 0; i < n; ++i) {
        const double x0 = p[2 * i], y0 = p[2 * i + 1], x1 = p[2 * ((i + 1) % n)], y1 = p[2 * ((i + 1) % n) + 1];
        if ((y0 <= cy) != (y1 <= cy)) crossings.push_back(x0 + (cy - y0) / (y1 - y0) * (x1 - x0));
      }
      std::sort(crossings.begin(), crossings.end());
      for (size_t k = 0; k + 1 < crossings.size(); k += 2) {
        // Pixels whose centres x + 0.5 lie in [a, b).
        const int first = std::max(0, int(std::ceil(crossings[k] - 0.5))), last = std::min(width, int(std::ceil(crossings[k + 1] - 0.5)));
        for (int x = first; x < last; ++x) mask[size_t(y) * size_t(width) + size_t(x)] = 1;
      }
    }
  }
  return mask;
}

namespace {

std::string annotationField(const json& a, const char* key) { return cocoField("annotations", a, key); }

// COCO's three mask forms as compressed RLE: an RLE whose counts are a string, an uncompressed
// RLE (counts a list of run lengths, column-major, starting with zeros), or polygons.
std::string maskAsRle(const json& a, const fs::path& coco_file, int width, int height) {
  const std::string field = annotationField(a, "segmentation");
  if (!a.contains("segmentation")) throw InputError(coco_file, field, "missing (training needs the instance mask)");
  const json& seg = a.at("segmentation");
  std::vector<uint8_t> mask(size_t(width) * size_t(height), 0);
  if (seg.is_object()) {
    if (!seg.contains("counts")) throw InputError(coco_file, field + ".counts", "missing");
    const json& counts = seg.at("counts");
    if (seg.contains("size")) {
      const json& size = seg.at("size");
      if (!size.is_array() || size.size() != 2 || !size[0].is_number_integer() || !size[1].is_number_integer())
        throw InputError(coco_file, field + ".size", "expected [height, width]");
      if (size[0].get<int64_t>() != height || size[1].get<int64_t>() != width)
        throw InputError(coco_file, field + ".size", size.dump() + " is not the image's [height, width] [" + std::to_string(height) + ", " + std::to_string(width) + "]");
    }
    if (counts.is_string()) {
      try {
        decodeCocoRle(counts.get<std::string>(), width, height);  // validates it
      } catch (const std::exception& e) {
        throw InputError(coco_file, field + ".counts", e.what());
      }
      return counts.get<std::string>();
    }
    if (!counts.is_array()) throw InputError(coco_file, field + ".counts", "expected an RLE string or a list of run lengths");
    size_t pos = 0;
    uint8_t value = 0;
    for (const json& run : counts) {
      if (!run.is_number_integer() || run.get<int64_t>() < 0) throw InputError(coco_file, field + ".counts", "run lengths must be non-negative integers");
      const size_t n = run.get<size_t>();
      if (pos + n > mask.size()) throw InputError(coco_file, field + ".counts", "runs cover more than the image");
      for (size_t k = pos; k < pos + n; ++k) mask[(k % size_t(height)) * size_t(width) + k / size_t(height)] = value;
      pos += n;
      value ^= 1;
    }
    if (pos != mask.size()) throw InputError(coco_file, field + ".counts", "runs do not cover the image");
  } else if (seg.is_array()) {
    std::vector<std::vector<double>> polygons;
    for (const json& polygon : seg) {
      if (!polygon.is_array() || polygon.size() < 6 || polygon.size() % 2) throw InputError(coco_file, field, "a polygon needs at least 3 (x, y) pairs");
      for (const json& c : polygon)
        if (!c.is_number()) throw InputError(coco_file, field, "polygon coordinates must be numbers");
      polygons.push_back(polygon.get<std::vector<double>>());
    }
    mask = rasterizePolygons(polygons, width, height);
  } else {
    throw InputError(coco_file, field, "is neither an RLE nor a list of polygons");
  }
  return encodeCocoRle(mask, width, height);
}

InstanceLabel instanceLabel(const json& a, const fs::path& coco_file, const TrainingSet& set, int width, int height) {
  const CseAnnotation cse = parseCseAnnotation(a, coco_file, width, height, /*require_cse=*/true, [&](const std::string& mesh) -> int64_t {
    const int k = set.objectIndex(mesh);
    return k < 0 ? 0 : set.objects[size_t(k)]->vertices;
  });
  InstanceLabel l;
  l.object = set.objectIndex(cse.ref_model);
  l.gt_id = cse.gt_id;
  l.ignore = cse.ignore;
  for (int k = 0; k < 4; ++k) l.bbox[k] = float(cse.bbox[k]);
  l.rle = maskAsRle(a, coco_file, width, height);
  for (size_t k = 0; k < cse.dp_x.size(); ++k) {
    // x_img = x0 + dp_x * w / 256 in continuous coordinates; pixel centres are at +0.5.
    LabelPoint p;
    p.x = l.bbox[0] + cse.dp_x[k] * l.bbox[2] / 256.f - 0.5f;
    p.y = l.bbox[1] + cse.dp_y[k] * l.bbox[3] / 256.f - 0.5f;
    p.vertex = cse.dp_vertex[k];
    l.keypoints.push_back(p);
  }
  return l;
}

// Appends the images and CSE instances of one COCO file. canomap's own scene files
// (`canomap_scene`) name each image's dense vertex and instance maps by its id, and every
// annotation in them must carry the CSE fields; in other files, crowd regions and instances
// without CSE labels are skipped and images are checked to exist.
void appendCocoFile(const fs::path& coco_file, const fs::path& image_root, bool canomap_scene, TrainingSet& set) {
  try {
    const json coco = readJsonFile(coco_file);
    if (!coco.is_object() || !coco.contains("images") || !coco.contains("annotations") || !coco.at("images").is_array() ||
        !coco.at("annotations").is_array())
      throw InputError(coco_file, "", "not a COCO file (needs the arrays images and annotations)");
    std::map<int64_t, size_t> by_id;
    for (const json& record : coco.at("images")) {
      const CocoImage im = parseCocoImage(record, coco_file);
      if (by_id.count(im.id)) throw InputError(coco_file, cocoField("images", record, "id"), "appears twice");
      ImageRecord r;
      r.image = image_root / im.file_name;
      r.width = im.width;
      r.height = im.height;
      r.coco_file = coco_file;
      if (canomap_scene) {
        char stem[16];
        std::snprintf(stem, sizeof stem, "%06d", int(im.id));
        if (fs::exists(image_root / "canomap" / "vertex" / (std::string(stem) + ".exr"))) {
          r.vertex_map = image_root / "canomap" / "vertex" / (std::string(stem) + ".exr");
          r.instance_map = image_root / "canomap" / "instance" / (std::string(stem) + ".png");
        }
      }
      if (!fs::exists(r.image)) throw InputError(coco_file, cocoField("images", record, "file_name"), "no such file " + r.image.string());
      // The header's size now, before a run folder exists (a loader thread would find it mid-run).
      const auto [w, h] = imageSize(r.image);
      if (w != r.width || h != r.height)
        throw InputError(coco_file, cocoField("images", record, "width"), std::to_string(r.width) + "x" + std::to_string(r.height) + " but " +
                                                                             r.image.string() + " is " + std::to_string(w) + "x" + std::to_string(h));
      by_id[im.id] = set.images.size();
      set.images.push_back(std::move(r));
    }
    for (const json& a : coco.at("annotations")) {
      if (!a.is_object() || !a.contains("image_id") || !a.at("image_id").is_number_integer())
        throw InputError(coco_file, cocoField("annotations", a, "image_id"), "missing or not an integer");
      auto it = by_id.find(a.at("image_id").get<int64_t>());
      if (it == by_id.end()) throw InputError(coco_file, cocoField("annotations", a, "image_id"), "no such image");
      // Plain COCO records in foreign files (no CSE fields) and crowd regions carry no labels.
      if (!canomap_scene && (!a.contains("dp_vertex") || (a.contains("iscrowd") && a.at("iscrowd") == 1))) continue;
      ImageRecord& image = set.images[it->second];
      image.instances.push_back(instanceLabel(a, coco_file, set, image.width, image.height));
    }
  } catch (const nlohmann::json::exception& e) {  // none expected: every field is read through the checks above
    throw InputError(coco_file, "", e.what());
  }
}

// The view that centres `focus`, its box moved by (dx, dy) of its size, with the box's longer side
// at `extent` of the input.
ViewTransform instanceCrop(const InstanceLabel& focus, double dx, double dy, double extent, int input_width, int input_height) {
  const double bw = focus.bbox[2], bh = focus.bbox[3];
  return cropView(focus.bbox[0] + bw / 2 - 0.5 + dx * bw, focus.bbox[1] + bh / 2 - 0.5 + dy * bh, bw, bh, extent, input_width, input_height);
}

}  // namespace

TrainingSet loadTrainingSet(const std::vector<fs::path>& datasets, std::vector<std::shared_ptr<ObjectData>> objects, const CocoInput& coco) {
  TrainingSet set;
  set.objects = std::move(objects);
  for (const auto& [name, bundle] : coco.bundles) {
    if (set.objectIndex(name) >= 0) continue;
    auto object = loadObjectData(bundle);
    object->name = name;
    set.objects.push_back(std::move(object));
  }
  for (const fs::path& data : datasets) {
    if (data.extension() == ".json") {
      appendCocoFile(data, coco.image_root.empty() ? data.parent_path() : coco.image_root, false, set);
      continue;
    }
    for (const DatasetObjectRecord& r : readDatasetObjects(data, coco.bundles))
      if (set.objectIndex(r.name) < 0) set.objects.push_back(loadObjectData(r.bundle));
    // The dataset's split (required), and its deformed split when it has one.
    const std::vector<std::string> splits = datasetSplits(data);
    if (!fs::is_directory(data / splits[0])) throw InputError(data / splits[0], "", "no such split folder");
    std::vector<fs::path> scenes;
    for (const std::string& split : splits)
      if (fs::is_directory(data / split))
        for (const auto& e : fs::directory_iterator(data / split))
          if (e.is_directory()) scenes.push_back(e.path());
    std::sort(scenes.begin(), scenes.end());
    for (const fs::path& scene : scenes) appendCocoFile(scene / "scene_gt_coco.json", scene, true, set);
  }
  return set;
}

cv::Mat darkerCapture(const cv::Mat& bgr, double factor, uint64_t seed) {
  if (bgr.type() != CV_8UC3) throw Error("darkerCapture expects an 8-bit BGR image");
  static const auto to_linear = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[size_t(i)] = float(srgbToLinear(i / 255.0));
    return t;
  }();
  constexpr int kSteps = 65535;  // linear -> 8-bit sRGB; steps of 1.5e-5 keep the darkest codes exact
  static const auto to_srgb8 = [] {
    std::vector<uint8_t> t(kSteps + 1);
    for (int i = 0; i <= kSteps; ++i) t[size_t(i)] = uint8_t(std::lround(std::clamp(linearToSrgb(double(i) / kSteps), 0.0, 1.0) * 255));
    return t;
  }();
  std::mt19937_64 rng(seed);
  auto uniform = [&](std::pair<double, double> r) { return r.first + (r.second - r.first) * (double(rng() >> 11) * 0x1.0p-53); };
  const double shot = uniform(kSensorShotNoise), read = uniform(kSensorReadNoise);
  cv::Mat gaussian(bgr.size(), CV_32FC3);
  cv::RNG(rng()).fill(gaussian, cv::RNG::NORMAL, 0, 1);
  cv::Mat out(bgr.size(), CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    const float* g = gaussian.ptr<float>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int i = 0; i < 3 * bgr.cols; ++i) {
      const double s = to_linear[in[i]] * factor;
      const double v = std::clamp(s + sensorNoiseSigma(s, shot, read) * g[i], 0.0, 1.0);
      o[i] = to_srgb8[size_t(std::lround(v * kSteps))];
    }
  }
  return out;
}

Sample makeSample(const ImageRecord& r, const TrainingSet& set, const AugmentOptions& o, uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&](double a, double b) { return a + (b - a) * (double(rng() >> 11) * 0x1.0p-53); };
  cv::Mat bgr = cv::imread(r.image.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw InputError(r.image, "", "cannot decode the image");
  if (o.augment && o.low_light_probability > 0 && uniform(0, 1) < o.low_light_probability)
    bgr = darkerCapture(bgr, std::exp(uniform(std::log(o.low_light_min), std::log(o.low_light_max))), rng());
  bgr = applyExposureGain(bgr, exposureGain(bgr, o.exposure_target, o.max_exposure_gain));
  // Instance labels per pixel: the dense instance map, or the RLE masks.
  if (bgr.cols != r.width || bgr.rows != r.height)
    throw InputError(r.coco_file, "images[" + r.image.filename().string() + "]", "says " + std::to_string(r.width) + "x" + std::to_string(r.height) +
                                                                                   ", the image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows));
  if (r.instances.size() > 65535) throw InputError(r.coco_file, "annotations", "more than 65535 instances in " + r.image.string());
  cv::Mat labels(bgr.rows, bgr.cols, CV_16U, cv::Scalar(0));
  for (size_t i = 0; i < r.instances.size(); ++i) {
    const auto m = decodeCocoRle(r.instances[i].rle, bgr.cols, bgr.rows);
    for (int y = 0; y < bgr.rows; ++y)
      for (int x = 0; x < bgr.cols; ++x)
        if (m[size_t(y) * bgr.cols + x]) labels.at<uint16_t>(y, x) = uint16_t(i + 1);
  }
  // Flip only when every object in the image has a symmetry map good enough to relabel through.
  bool can_flip = o.augment;
  for (const auto& inst : r.instances) {
    const ObjectData& obj = *set.objects[size_t(inst.object)];
    can_flip = can_flip && !obj.flip_map.empty() && obj.flip_residual <= o.flip_max_residual;
  }
  const bool flip = can_flip && uniform(0, 1) < o.flip_probability;

  // Affine map input image -> network input: scale, translate (and mirror). A crop sample
  // centres one instance at a size drawn from the crop range; a whole-image sample scales the
  // image (log-uniform) and keeps the first instance's box centre in view.
  ViewTransform view = fitView(bgr.cols, bgr.rows, o.width, o.height);
  bool points = true;  // the sample carries correspondence points (the embedding loss)
  double far_factor = 1;  // > 1: the image is first reduced this many times (a far crop)
  int focus = -1;         // the instance a crop centres
  if (o.augment) {
    std::vector<const InstanceLabel*> focusable;
    for (const auto& inst : r.instances)
      if (croppable(inst)) focusable.push_back(&inst);
    if (!focusable.empty() && uniform(0, 1) < o.crop_probability) {
      const InstanceLabel& focused = *focusable[size_t(rng() % focusable.size())];
      focus = int(&focused - r.instances.data());
      const double dx = uniform(-o.crop_jitter, o.crop_jitter), dy = uniform(-o.crop_jitter, o.crop_jitter);
      view = instanceCrop(focused, dx, dy, uniform(o.crop_extent_min, o.crop_extent_max), o.width, o.height);
      // A far object's crop: the instance seen with 1/k of its pixels, then enlarged k times more.
      if (uniform(0, 1) < o.far_crop_probability) far_factor = std::exp(uniform(0.0, std::log(o.far_crop_max)));
    } else {
      const double factor = std::exp(uniform(std::log(o.scale_min), std::log(o.scale_max)));
      const double s = view.scale * factor;
      points = factor >= o.points_min_scale;
      double cx = bgr.cols / 2.0, cy = bgr.rows / 2.0;
      if (!r.instances.empty()) cx = r.instances[0].bbox[0] + r.instances[0].bbox[2] / 2, cy = r.instances[0].bbox[1] + r.instances[0].bbox[3] / 2;
      const double jitter_x = std::abs(o.width - bgr.cols * s) / 2 + 0.25 * o.width, jitter_y = std::abs(o.height - bgr.rows * s) / 2 + 0.25 * o.height;
      view = {s, o.width / 2.0 - cx * s + uniform(-jitter_x, jitter_x) * 0.5, o.height / 2.0 - cy * s + uniform(-jitter_y, jitter_y) * 0.5};
    }
  } else if (o.crop_instance >= 0) {
    if (size_t(o.crop_instance) >= r.instances.size())
      throw Error("makeSample: instance " + std::to_string(o.crop_instance) + " of " + r.image.string() + ", which has " + std::to_string(r.instances.size()));
    focus = o.crop_instance;
    view = instanceCrop(r.instances[size_t(o.crop_instance)], 0, 0, 0.5 * (o.crop_extent_min + o.crop_extent_max), o.width, o.height);
  }
  const double s = view.scale, tx = view.tx, ty = view.ty;
  cv::Mat M = (cv::Mat_<double>(2, 3) << s, 0, tx, 0, s, ty);
  if (flip) M = (cv::Mat_<double>(2, 3) << -s, 0, o.width - 1 - tx, 0, s, ty);
  // A far crop warps a reduced image (area-averaged, as a sensor would): image pixel x is
  // reduced pixel (x + 0.5) / k - 0.5, so input = M (k x_reduced + (k - 1) / 2).
  cv::Mat source = bgr, source_to_input = M;
  if (far_factor > 1) {
    cv::resize(bgr, source, cv::Size(std::max(1, int(std::lround(bgr.cols / far_factor))), std::max(1, int(std::lround(bgr.rows / far_factor)))), 0, 0,
               cv::INTER_AREA);
    const double kx = double(bgr.cols) / source.cols, ky = double(bgr.rows) / source.rows;
    source_to_input = M.clone();
    source_to_input.at<double>(0, 0) = M.at<double>(0, 0) * kx, source_to_input.at<double>(0, 2) = M.at<double>(0, 2) + M.at<double>(0, 0) * (kx - 1) / 2;
    source_to_input.at<double>(1, 1) = M.at<double>(1, 1) * ky, source_to_input.at<double>(1, 2) = M.at<double>(1, 2) + M.at<double>(1, 1) * (ky - 1) / 2;
  }
  cv::Mat warped;
  cv::warpAffine(source, warped, source_to_input, cv::Size(o.width, o.height), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(kPadBgr[0], kPadBgr[1], kPadBgr[2]));
  // The label of a stride-4 cell: the image pixel nearest the cell's centre (input 4i + 1.5),
  // mapped back through the view, so that a mirrored view labels the mirrored cells.
  cv::Mat inverse;
  cv::invertAffineTransform(M, inverse);
  auto cellLabel = [&](int i, int j) -> uint16_t {
    const double X = i * kStride + (kStride - 1) / 2.0, Y = j * kStride + (kStride - 1) / 2.0;
    const double x = inverse.at<double>(0, 0) * X + inverse.at<double>(0, 1) * Y + inverse.at<double>(0, 2);
    const double y = inverse.at<double>(1, 0) * X + inverse.at<double>(1, 1) * Y + inverse.at<double>(1, 2);
    const int px = int(std::floor(x + 0.5)), py = int(std::floor(y + 0.5));
    return px < 0 || py < 0 || px >= labels.cols || py >= labels.rows ? uint16_t(0) : labels.at<uint16_t>(py, px);
  };
  auto map = [&](double x, double y) {
    return std::pair<float, float>(float(M.at<double>(0, 0) * x + M.at<double>(0, 2)), float(M.at<double>(1, 1) * y + M.at<double>(1, 2)));
  };

  Sample out;
  out.flipped = flip;
  // Photometric augmentation in float RGB.
  cv::Mat rgb;
  cv::cvtColor(warped, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(rgb, CV_32FC3, 1.0 / 255.0);
  if (o.augment) {
    // Camera response first (white balance, exposure in linear light, gamma), then the
    // colour jitter, blur, sensor noise and the JPEG codec, in the order a camera applies them.
    std::vector<cv::Mat> channels;
    cv::split(rgb, channels);
    for (auto& c : channels) c *= 1 + uniform(-o.white_balance, o.white_balance);
    cv::merge(channels, rgb);
    const double gamma = std::exp(uniform(std::log(o.gamma_min), std::log(o.gamma_max)));
    const double exposure = uniform(0, 1) < o.exposure_probability ? std::exp(uniform(std::log(o.exposure_min), std::log(o.exposure_max))) : 1.0;
    rgb = cv::max(rgb, 0.0);
    cv::pow(rgb, gamma, rgb);
    rgb *= std::pow(exposure, 1 / 2.2);  // sRGB is about linear^(1/2.2)
    const double brightness = uniform(-o.color_jitter, o.color_jitter) * 0.4, contrast = 1 + uniform(-o.color_jitter, o.color_jitter);
    const double saturation = 1 + uniform(-o.color_jitter, o.color_jitter);
    cv::Mat grey;
    cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
    cv::Mat grey3;
    cv::cvtColor(grey, grey3, cv::COLOR_GRAY2RGB);
    rgb = grey3 + (rgb - grey3) * saturation;
    const cv::Scalar mean = cv::mean(rgb);
    rgb = (rgb - mean) * contrast + mean + cv::Scalar::all(brightness);
    if (uniform(0, 1) < o.blur_probability) {
      const double sigma = uniform(0.3, 1.5);
      cv::GaussianBlur(rgb, rgb, cv::Size(0, 0), sigma);
    }
    if (o.noise_sigma > 0) {
      cv::Mat noise(rgb.size(), CV_32FC3);
      cv::theRNG().state = rng();  // OpenCV's RNG, seeded from ours
      cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(uniform(0, o.noise_sigma)));
      rgb += noise;
    }
    if (uniform(0, 1) < o.jpeg_probability) {
      const int quality = o.jpeg_quality_min + int(rng() % uint64_t(std::max(1, o.jpeg_quality_max - o.jpeg_quality_min + 1)));
      cv::Mat bytes8;
      rgb.convertTo(bytes8, CV_8UC3, 255.0);  // saturating
      std::vector<uchar> jpeg;
      cv::imencode(".jpg", bytes8, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality});
      cv::imdecode(jpeg, cv::IMREAD_UNCHANGED).convertTo(rgb, CV_32FC3, 1.0 / 255.0);  // channel order kept (no conversion on either side)
    }
  }
  const int W = o.width, H = o.height;
  out.image.resize(size_t(3) * W * H);
  writeNetworkInput(rgb, out.image.data());

  // Targets at stride 4.
  const int w4 = W / kStride, h4 = H / kStride, C = int(set.objects.size());
  out.segmentation.assign(size_t(w4) * h4, 0);
  out.centre.assign(size_t(C) * w4 * h4, 0.f);
  out.size.assign(size_t(2) * w4 * h4, 0.f);
  out.size_weight.assign(size_t(w4) * h4, 0.f);
  if (focus >= 0) out.instance.assign(size_t(w4) * h4, 0.f);
  for (int y = 0; y < h4; ++y)
    for (int x = 0; x < w4; ++x) {
      const uint16_t l = cellLabel(x, y);
      if (l) out.segmentation[size_t(y) * w4 + x] = r.instances[l - 1].ignore ? kIgnoreLabel : r.instances[l - 1].object + 1;
      if (focus >= 0 && l == focus + 1) out.instance[size_t(y) * w4 + x] = 1.f;
    }
  for (size_t i = 0; i < r.instances.size(); ++i) {
    const InstanceLabel& inst = r.instances[i];
    if (inst.ignore) continue;
    auto [ax, ay] = map(inst.bbox[0], inst.bbox[1]);
    auto [bx, by] = map(inst.bbox[0] + inst.bbox[2], inst.bbox[1] + inst.bbox[3]);
    const double x0 = std::max(0.0, double(std::min(ax, bx))), x1 = std::min(double(W), double(std::max(ax, bx)));
    const double y0 = std::max(0.0, double(std::min(ay, by))), y1 = std::min(double(H), double(std::max(ay, by)));
    if (x1 - x0 < 2 || y1 - y0 < 2) continue;
    const double cx = (x0 + x1) / 2 / kStride - 0.5, cy = (y0 + y1) / 2 / kStride - 0.5;
    const double sigma = std::max(0.8, std::sqrt((x1 - x0) * (y1 - y0)) / kStride / 6.0);
    float* heat = out.centre.data() + size_t(inst.object) * w4 * h4;
    for (int y = 0; y < h4; ++y)
      for (int x = 0; x < w4; ++x) {
        const double g = std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * sigma * sigma));
        heat[size_t(y) * w4 + x] = std::max(heat[size_t(y) * w4 + x], float(g));
      }
    const int px = std::clamp(int(std::lround(cx)), 0, w4 - 1), py = std::clamp(int(std::lround(cy)), 0, h4 - 1);
    heat[size_t(py) * w4 + px] = 1.f;
    out.size[size_t(py) * w4 + px] = float((x1 - x0) / W);
    out.size[size_t(w4) * h4 + size_t(py) * w4 + px] = float((y1 - y0) / H);
    out.size_weight[size_t(py) * w4 + px] = 1.f;
  }

  // Points: the keypoints, plus pixels sampled from the dense vertex map.
  auto add_point = [&](float x, float y, int32_t vertex, int object) {
    if (!points) return;
    auto [u, v] = map(x, y);
    if (u < 0 || v < 0 || u > W - 1 || v > H - 1) return;
    const ObjectData& obj = *set.objects[size_t(object)];
    out.points.push_back({u, v, flip ? obj.flip_map[size_t(vertex)] : vertex});
    out.point_object.push_back(object);
  };
  for (const auto& inst : r.instances)
    if (!inst.ignore)
      for (const auto& p : inst.keypoints) add_point(p.x, p.y, p.vertex, inst.object);
  if (o.dense_points > 0 && !r.vertex_map.empty()) {
    const Plane<uint32_t> vertex = readExrUint(r.vertex_map);
    const Plane<uint8_t> instance = readPngGray(r.instance_map);
    for (const auto& inst : r.instances) {
      if (inst.ignore) continue;
      std::vector<std::pair<int, int>> pixels;
      for (int y = 0; y < instance.height; ++y)
        for (int x = 0; x < instance.width; ++x)
          if (instance.at(x, y) == inst.gt_id + 1 && vertex.at(x, y) > 0) pixels.emplace_back(x, y);
      for (int k = 0; k < o.dense_points && !pixels.empty(); ++k) {
        const auto [x, y] = pixels[size_t(rng() % pixels.size())];
        add_point(float(x), float(y), int32_t(vertex.at(x, y) - 1), inst.object);
      }
    }
  }
  return out;
}

}  // namespace canomap::trainer
