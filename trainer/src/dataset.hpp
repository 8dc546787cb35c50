// Training data for the CSE model: images with per-instance masks, boxes and (pixel, vertex)
// labels from canomap datasets, the objects' fixed LBO bases, symmetry maps and geodesics, and
// the seeded augmentation that turns a record into a network-sized sample. No torch here.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "canomap/core/bundle.hpp"
#include "canomap/core/dataset_objects.hpp"
#include "canomap/core/mesh.hpp"
#include "canomap/core/npy.hpp"
#include "canomap/trainer/input_view.hpp"

namespace cv {
class Mat;
}

namespace canomap::trainer {

struct ObjectData {
  std::string name;
  std::filesystem::path bundle;
  double diameter_m = 0;
  int64_t vertices = 0;
  int K = 0;
  std::vector<float> phi;          // [N, K] row-major (lbo_basis.npy)
  std::vector<int32_t> symmetry;   // [N] the bundle's mirror involution (exported), empty when it has none
  // Labels of horizontally flipped samples: the vertex nearest to each vertex's reflection across
  // the bundle's mirror plane. Not an involution, but closer than one: a perfect matching must
  // pair far-apart vertices where the two sides' triangulations differ (duck: 2.0% vs 5.8% of the
  // diameter, armadillo: 1.5% vs 4.7%).
  std::vector<int32_t> flip_map;
  double flip_residual = 0;        // mean |reflect(v) - v_flip_map| / diameter
  std::shared_ptr<const BundleGeodesics> geodesics;  // [N, N] float16 metres
  Vertices canonical;              // canonical.ply (for export)
  Faces faces;
  // Geodesic row of vertex a (metres) into out[0..N).
  void geodesicRow(int32_t a, float* out) const;
  void geodesicRow(int32_t a, const int64_t* columns, int64_t n, float* out) const;  // the entries `columns` of row a
  float geodesic(int32_t a, int32_t b) const;
};
std::shared_ptr<ObjectData> loadObjectData(const std::filesystem::path& bundle);

struct LabelPoint {
  float x = 0, y = 0;   // pixel coordinates, centres at integers
  int32_t vertex = 0;   // canonical vertex
};

struct InstanceLabel {
  int object = 0;  // index into TrainingSet::objects
  int gt_id = 0;
  float bbox[4] = {0, 0, 0, 0};  // COCO [x, y, w, h]
  std::string rle;               // COCO compressed RLE of the visible mask
  bool ignore = false;           // COCO's ignore: its pixels are left out of the segmentation loss, no centre or keypoints
  std::vector<LabelPoint> keypoints;
};

struct ImageRecord {
  std::filesystem::path image;
  std::filesystem::path coco_file;  // the file that lists it (for errors)
  int width = 0, height = 0;
  std::vector<InstanceLabel> instances;
  std::filesystem::path vertex_map, instance_map;  // canomap dense maps (empty when absent)
};

struct TrainingSet {
  std::vector<std::shared_ptr<ObjectData>> objects;
  std::vector<ImageRecord> images;
  int objectIndex(const std::string& name) const;  // -1 if absent
};

// detectron2-style CSE COCO files among the inputs: their ref_model names are matched to the
// names of these bundles (--bundle NAME=DIR, or DIR named as its bundle), and their file_names
// are read under image_root (default: the JSON file's folder).
struct CocoInput {
  BundleLocations bundles;  // also where a dataset's moved bundles are (checked by checksum)
  std::filesystem::path image_root;
};

// Reads datasets made by canomap generate (their canomap/objects.json names the bundles) and
// COCO files (paths ending in .json). Objects are matched by name across datasets; `objects` may
// hold them already (training and validation sets share one list).
TrainingSet loadTrainingSet(const std::vector<std::filesystem::path>& datasets, std::vector<std::shared_ptr<ObjectData>> objects = {},
                            const CocoInput& coco = {});

// An instance's COCO polygons ([x0, y0, x1, y1, ...] in pixel-corner coordinates) as a
// row-major mask: the union of the pixels whose centres lie inside each polygon (even-odd rule).
// pycocotools' rasterizer may differ by a pixel along edges passing near pixel centres.
std::vector<uint8_t> rasterizePolygons(const std::vector<std::vector<double>>& polygons, int width, int height);

struct AugmentOptions {
  int width = 320, height = 240;  // network input
  bool augment = true;            // false: scale to fit, centred, no flip or photometric changes
  // Auto-exposure of every frame before its view and augmentation, as inference applies it
  // (input_view.hpp): a dim frame is seen as inference will see it. 0: off.
  double exposure_target = kExposureTarget, max_exposure_gain = kMaxExposureGain;
  // With this probability a frame is first seen as a darker capture of it (darkerCapture), its
  // light times a factor log-uniform in [low_light_min, low_light_max].
  double low_light_probability = 0, low_light_min = 1.0 / 128, low_light_max = 0.25;
  double flip_probability = 0.5;
  double flip_max_residual = 0.03;  // objects whose flip_residual exceeds it are not flipped
  // Whole-image samples: the image scaled by s * (scale to fit), s log-uniform in [scale_min, scale_max].
  // Those drawn below points_min_scale carry no correspondence points: they train detection and
  // masks of small instances, while the embedding is learned at the frames' own scale and the
  // crops' (where inference reads it).
  double scale_min = 0.25, scale_max = 1.3, points_min_scale = 0.75;
  // Instance crops (the view the second pass of inference sees, cropView): one instance's box
  // centred, its longer side at a fraction of the input drawn from [crop_extent_min, max], the
  // centre moved by up to crop_jitter of the box.
  double crop_probability = 0.5;
  double crop_extent_min = 0.45, crop_extent_max = 0.8, crop_jitter = 0.1;
  // This share of the crops shows the instance as from farther away: the image reduced by a
  // factor log-uniform in [1, far_crop_max] first, so the crop enlarges fewer pixels (blurred,
  // as inference's crop of a far object is).
  double far_crop_probability = 0.3, far_crop_max = 5;
  // Without augmentation: >= 0 views instance k as inference's second pass does (its box centred,
  // the longer side at the crop range's middle, no jitter); -1 the whole image, scaled to fit.
  int crop_instance = -1;
  double color_jitter = 0.3, blur_probability = 0.2, noise_sigma = 0.02;
  // What the renderer does not vary: exposure (x0.2..x2 in linear light, with this probability),
  // gamma, white balance (per-channel gain 1 +- white_balance) and JPEG compression.
  double exposure_probability = 0.3, exposure_min = 0.3, exposure_max = 2.0;
  double gamma_min = 0.8, gamma_max = 1.25, white_balance = 0.1;
  double jpeg_probability = 0.2;
  int jpeg_quality_min = 30, jpeg_quality_max = 95;
  int dense_points = 128;
};


constexpr int kStride = 4;  // output maps are at 1/4 of the input resolution
// Segmentation target of the pixels of instances marked `ignore` (libtorch's cross-entropy
// default ignore_index): they count neither as object nor as background.
constexpr int64_t kIgnoreLabel = -100;

struct Sample {
  std::vector<float> image;        // [3, H, W], normalized RGB
  std::vector<int64_t> segmentation;  // [H/4, W/4]: 0 background, object + 1
  std::vector<float> centre;       // [C, H/4, W/4] Gaussian peaks at box centres
  std::vector<float> size;         // [2, H/4, W/4] box (w, h) / input size at the peak cells
  std::vector<float> size_weight;  // [H/4, W/4] 1 at the peak cells
  // Crop samples: [H/4, W/4] 1 at the cells of the instance the crop centres, 0 elsewhere (other
  // instances of its object too). Empty for whole-image samples, which train no instance mask.
  std::vector<float> instance;
  std::vector<LabelPoint> points;  // in input pixels
  std::vector<int> point_object;
  bool flipped = false;
};

// An instance a crop can centre: not ignored, and a box of at least 2 x 2 pixels.
inline bool croppable(const InstanceLabel& inst) { return !inst.ignore && inst.bbox[2] >= 2 && inst.bbox[3] >= 2; }

// The frame a camera would have captured with `factor` times its light (8-bit BGR in and out):
// the linear signal scaled, the camera's shot and read noise at that level (sensor_noise.hpp),
// and 8-bit sRGB again. Auto-exposure then brightens it as inference brightens a dark frame:
// in a dim room the recipe's frames have a twentieth of their light, and the noise and the
// coarse 8-bit levels of such a frame are what a model that never saw one fails on.
cv::Mat darkerCapture(const cv::Mat& bgr, double factor, uint64_t seed);

// Decodes and augments one record; every random choice comes from `seed`.
Sample makeSample(const ImageRecord& record, const TrainingSet& set, const AugmentOptions& options, uint64_t seed);


uint64_t mixSeed(uint64_t a, uint64_t b);

}  // namespace canomap::trainer
