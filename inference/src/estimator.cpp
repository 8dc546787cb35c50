#include "estimator.hpp"

#include "canomap/parts/parts.hpp"
#include "canomap/inference/deformation.hpp"
#include "canomap/robot/grasp.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/mesh_io.hpp"
#include "matching.hpp"
#include "pose.hpp"

namespace canomap::inference {

namespace fs = std::filesystem;

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

struct Peak {
  double u = 0, v = 0, w = 1, h = 1;  // image pixels
  float score = 0;                     // centre logit
};

// CenterNet decoding: local maxima (3x3) of the object's centre probability above the threshold.
std::vector<Peak> centrePeaks(const OutputMaps& maps, int object, double threshold) {
  std::vector<Peak> peaks;
  const int c = maps.centreChannel(object), sc = maps.sizeChannel();
  const double logit = std::log(threshold / (1 - threshold));
  const InputTransform& t = maps.transform();
  for (int j = 0; j < maps.height(); ++j)
    for (int i = 0; i < maps.width(); ++i) {
      const float v = maps.at(c, j, i);
      if (v < logit) continue;
      bool is_max = true;
      for (int dj = -1; dj <= 1 && is_max; ++dj)
        for (int di = -1; di <= 1 && is_max; ++di) {
          const int jj = j + dj, ii = i + di;
          if ((di || dj) && jj >= 0 && ii >= 0 && jj < maps.height() && ii < maps.width())
            is_max = maps.at(c, jj, ii) < v || (maps.at(c, jj, ii) == v && (dj > 0 || (dj == 0 && di > 0)));
        }
      if (!is_max) continue;
      Peak p;
      const double x = (i + 0.5) * 4 - 0.5, y = (j + 0.5) * 4 - 0.5;  // map cell centre in input pixels
      p.u = (x - t.tx) / t.scale;
      p.v = (y - t.ty) / t.scale;
      p.w = std::max(4.0, maps.at(sc, j, i) * maps.inputWidth() / t.scale);
      p.h = std::max(4.0, maps.at(sc + 1, j, i) * maps.inputHeight() / t.scale);
      p.score = v;
      peaks.push_back(p);
    }
  // A weaker peak inside a stronger one's box is the same instance: an elongated object's
  // heatmap can peak twice (a 3000-step armadillo model split one instance in two that way).
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.score > b.score; });
  std::vector<Peak> kept;
  for (const Peak& p : peaks) {
    bool inside = false;
    for (const Peak& k : kept) inside = inside || (std::abs(p.u - k.u) < 0.5 * k.w && std::abs(p.v - k.v) < 0.5 * k.h);
    if (!inside) kept.push_back(p);
  }
  return kept;
}

// The peak whose box-normalized distance to pixel (u, v) is smallest (0 when there is none).
size_t nearestPeak(const std::vector<Peak>& peaks, double u, double v) {
  size_t best = 0;
  double best_d = 1e300;
  for (size_t k = 0; k < peaks.size(); ++k) {
    const double du = (u - peaks[k].u) / peaks[k].w, dv = (v - peaks[k].v) / peaks[k].h, d = du * du + dv * dv;
    if (d < best_d) best_d = d, best = k;
  }
  return best;
}

// Large instances: a coarser grid, so that matching and pose stay within their budget.
void thinToBudget(InstanceResult& inst, int step, int max_correspondences) {
  if (max_correspondences <= 0 || int64_t(inst.pixels.size()) <= max_correspondences) return;
  const int coarse = step * int(std::ceil(std::sqrt(double(inst.pixels.size()) / double(max_correspondences))));
  std::erase_if(inst.pixels, [&](const Eigen::Vector2i& p) { return p.x() % coarse != 0 || p.y() % coarse != 0; });
}

// One sampled pixel per network input pixel of the view the instance is read from (or every
// o.pixel_step-th image pixel).
int samplingStep(const InputTransform& t, const PoseOptions& o) { return o.pixel_step > 0 ? o.pixel_step : std::max(1, int(std::lround(1.0 / t.scale))); }

// An instance whose mask was set anew: its pixel count and its sampled pixels again.
void resample(InstanceResult& inst, int width, int height, const InputTransform& t, const PoseOptions& o) {
  const int step = samplingStep(t, o);
  inst.mask_pixels = 0;
  inst.pixels.clear();
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      if (!inst.mask[size_t(v) * width + u]) continue;
      ++inst.mask_pixels;
      if (u % step == 0 && v % step == 0) inst.pixels.emplace_back(u, v);
    }
  thinToBudget(inst, step, o.max_correspondences);
}

Points toPoints(const std::vector<Eigen::Vector3d>& v) {
  Points p(3, Eigen::Index(v.size()));
  for (size_t i = 0; i < v.size(); ++i) p.col(Eigen::Index(i)) = v[i];
  return p;
}

// The instance's depth points on its sampling grid, at most 1500 of them, evenly spread (for ICP
// more add time, not accuracy).
std::vector<Eigen::Vector3d> depthCloud(const InstanceResult& inst, const Frame& frame) {
  constexpr size_t kPoints = 1500;
  std::vector<Eigen::Vector3d> cloud;
  const size_t stride = std::max<size_t>(1, inst.pixels.size() / kPoints);
  for (size_t i = 0; i < inst.pixels.size(); i += stride) {
    const Eigen::Vector2i px = inst.pixels[i];
    const double z = frame.depth_m.at(px.x(), px.y());
    if (z > 0 && std::isfinite(z)) cloud.push_back(z * frame.camera.rayDirection(px.x(), px.y()));
  }
  return cloud;
}

// The rotation of a part can be fitted when its matched model points span a plane, not a line.
bool wellSpread(const Points& model, double min_extent_m) {
  if (model.cols() < 3) return false;
  const Eigen::Vector3d mean = model.rowwise().mean();
  const Eigen::Matrix3d cov = (model.colwise() - mean) * (model.colwise() - mean).transpose() / double(model.cols());
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov, Eigen::EigenvaluesOnly).eigenvalues();
  return std::sqrt(std::max(0.0, ev[1])) > min_extent_m;
}

// The class (0 background, 1 + object) the whole image's segmentation gives map cell (i, j).
int cellClass(const OutputMaps& whole, int j, int i) {
  int best = 0;
  for (int c = 1; c <= whole.objects(); ++c)
    if (whole.at(c, j, i) > whole.at(best, j, i)) best = c;
  return best;
}

// Image pixels per map cell (stride 4 of the input).
double cellPixels(const InputTransform& t) { return 16 / (t.scale * t.scale); }

// The image box of map cells i0..i1 x j0..j1 (each cell covers input pixels 4i - 0.5 .. 4i + 3.5).
InstanceBox cellBox(const InputTransform& t, int obj, int i0, int j0, int i1, int j1) {
  const double x0 = t.u(i0 * 4 - 0.5), x1 = t.u(i1 * 4 + 3.5), y0 = t.v(j0 * 4 - 0.5), y1 = t.v(j1 * 4 + 3.5);
  return {obj, (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0};
}

}  // namespace

std::vector<std::vector<Part>> readParts(const fs::path& file, const ModelFile& model) {
  std::vector<std::vector<Part>> parts(model.objects.size());
  if (file.empty()) return parts;
  const nlohmann::json doc = readJsonFile(file);
  std::string object = model.objects[0].name;
  if (doc.is_object() && doc.contains("object")) {
    if (!doc["object"].is_string()) throw InputError(file, "object", "expected the object's name");
    object = doc["object"].get<std::string>();
  }
  int o = -1;
  for (size_t i = 0; i < model.objects.size(); ++i)
    if (model.objects[i].name == object) o = int(i);
  if (o < 0) throw InputError(file, "object", "'" + object + "' is not an object of the model " + model.path.string());
  const ModelObject& mo = model.objects[size_t(o)];
  for (const PartDefinition& d : parsePartSet(doc, file, mo.vertex_count).parts) {
    Part part;
    part.name = d.name;
    part.vertices = d.vertices;
    for (int32_t i : part.vertices) part.centroid += mo.vertices.row(i).transpose();
    part.centroid /= double(part.vertices.size());
    parts[size_t(o)].push_back(std::move(part));
  }
  return parts;
}

std::vector<InstanceResult> decodeInstances(const OutputMaps& maps, int width, int height, const PoseOptions& o) {
  std::vector<InstanceResult> out;
  const InputTransform& transform = maps.transform();
  // Per-pixel class (segmentation logits read at every image pixel) and instance assignment.
  const int C = maps.objects();
  std::vector<int8_t> cls(size_t(width) * height, 0);
  std::vector<float> logits(size_t(C) + 1);
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      maps.sample(u, v, 0, C + 1, logits.data());
      cls[size_t(v) * width + u] = int8_t(std::max_element(logits.begin(), logits.end()) - logits.begin());
    }
  const int step = samplingStep(transform, o);

  for (int obj = 0; obj < C; ++obj) {
    const std::vector<Peak> peaks = centrePeaks(maps, obj, o.centre_threshold);
    const size_t instances = std::max<size_t>(1, peaks.size());
    std::vector<InstanceResult> found(instances);
    for (int v = 0; v < height; ++v)
      for (int u = 0; u < width; ++u) {
        if (cls[size_t(v) * width + u] != obj + 1) continue;
        InstanceResult& inst = found[nearestPeak(peaks, u, v)];
        if (inst.mask.empty()) inst.mask.assign(size_t(width) * height, 0);
        inst.mask[size_t(v) * width + u] = 1;
        ++inst.mask_pixels;
        if (u % step == 0 && v % step == 0) inst.pixels.emplace_back(u, v);
      }
    for (InstanceResult& inst : found) {
      if (inst.mask_pixels < o.min_pixels || inst.pixels.size() < 3) continue;
      thinToBudget(inst, step, o.max_correspondences);
      inst.object = obj;
      out.push_back(std::move(inst));
    }
  }

  return out;
}

std::vector<InstanceBox> instanceBoxes(const OutputMaps& whole, const PoseOptions& o) {
  std::vector<InstanceBox> boxes;
  const InputTransform& t = whole.transform();
  const int C = whole.objects();
  for (int obj = 0; obj < C; ++obj) {
    const std::vector<Peak> peaks = centrePeaks(whole, obj, o.centre_threshold);
    for (const Peak& p : peaks) boxes.push_back({obj, p.u, p.v, p.w, p.h});
    if (!peaks.empty()) continue;
    // No peak: the box of the map cells classed as the object, if they make an instance.
    int i0 = whole.width(), i1 = -1, j0 = whole.height(), j1 = -1, cells = 0;
    for (int j = 0; j < whole.height(); ++j)
      for (int i = 0; i < whole.width(); ++i) {
        if (cellClass(whole, j, i) != obj + 1) continue;
        ++cells, i0 = std::min(i0, i), i1 = std::max(i1, i), j0 = std::min(j0, j), j1 = std::max(j1, j);
      }
    if (cells * cellPixels(t) < o.min_pixels) continue;
    boxes.push_back(cellBox(t, obj, i0, j0, i1, j1));
  }
  return boxes;
}

std::vector<InstanceBox> leftoverBoxes(const OutputMaps& whole, const std::vector<InstanceResult>& seen, int width, int height, const PoseOptions& o) {
  std::vector<InstanceBox> boxes;
  const InputTransform& t = whole.transform();
  const int C = whole.objects(), w = whole.width(), h = whole.height();
  for (int obj = 0; obj < C; ++obj) {
    std::vector<int> sizes;
    for (const InstanceResult& inst : seen)
      if (inst.object == obj && inst.mask_pixels >= o.min_pixels) sizes.push_back(inst.mask_pixels);
    if (sizes.empty()) continue;  // no instance of it: instanceBoxes already took its pixels' extent
    std::nth_element(sizes.begin(), sizes.begin() + long(sizes.size() / 2), sizes.end());
    const double min_pixels = std::max(4.0 * o.min_pixels, 0.25 * sizes[sizes.size() / 2]);
    // The map cells classed as the object whose centre pixel no instance of it holds.
    cv::Mat1b left(h, w, uint8_t(0));
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i) {
        if (cellClass(whole, j, i) != obj + 1) continue;
        const int u = int(std::lround(t.u(i * 4 + 1.5))), v = int(std::lround(t.v(j * 4 + 1.5)));
        if (u < 0 || v < 0 || u >= width || v >= height) continue;
        bool held = false;
        for (const InstanceResult& inst : seen) held = held || (inst.object == obj && !inst.mask.empty() && inst.mask[size_t(v) * width + u]);
        left(j, i) = !held;
      }
    cv::Mat1i labels, stats;
    cv::Mat1d centroids;
    const int n = cv::connectedComponentsWithStats(left, labels, stats, centroids, 8, CV_32S);
    for (int l = 1; l < n; ++l) {
      if (stats(l, cv::CC_STAT_AREA) * cellPixels(t) < min_pixels) continue;
      const int i0 = stats(l, cv::CC_STAT_LEFT), j0 = stats(l, cv::CC_STAT_TOP);
      boxes.push_back(cellBox(t, obj, i0, j0, i0 + stats(l, cv::CC_STAT_WIDTH) - 1, j0 + stats(l, cv::CC_STAT_HEIGHT) - 1));
    }
  }
  return boxes;
}

// The network's mask is read from stride-4 maps and blurs at the silhouette; a posed mesh that
// lies on the depth image has the silhouette at the image's own resolution, and leaves out what
// occludes it.
void redrawMaskFromPose(InstanceResult& inst, const Frame& frame, const ModelObject& object, const RayCaster& caster, const Vertices& deformed_cam,
                        const PoseOptions& o) {
  const int W = frame.bgr.cols, H = frame.bgr.rows;
  const CameraIntrinsics& K = frame.camera;
  std::unique_ptr<RayCaster> deformed;
  const RayCaster* mesh = &caster;
  Pose T_world_cam = inst.T_cam_obj.inverse();  // the caster's world is the object frame
  SilhouetteWindow window;
  if (deformed_cam.rows() > 0) {
    deformed = std::make_unique<RayCaster>(1);
    deformed->addMesh(deformed_cam, object.faces, Pose::Identity());
    deformed->commit();
    mesh = deformed.get();
    T_world_cam = Pose::Identity();
    window = silhouetteWindow(K, deformed_cam, Pose::Identity(), 0);
  } else {
    window = silhouetteWindow(K, object.vertices, inst.T_cam_obj, 0);
  }
  if (window.behind) return;
  // The window also covers the network's mask (pieces beyond the posed mesh are looked at).
  int u0 = window.rect.x, v0 = window.rect.y, u1 = window.rect.x + window.rect.width - 1, v1 = window.rect.y + window.rect.height - 1;
  const InstanceBox box = maskBox(inst, W, H);
  if (box.w > 0) {
    u0 = std::min(u0, int(std::lround(box.u - (box.w - 1) / 2))), u1 = std::max(u1, int(std::lround(box.u + (box.w - 1) / 2)));
    v0 = std::min(v0, int(std::lround(box.v - (box.h - 1) / 2))), v1 = std::max(v1, int(std::lround(box.v + (box.h - 1) / 2)));
  }
  u0 = std::max(0, u0), v0 = std::max(0, v0), u1 = std::min(W - 1, u1), v1 = std::min(H - 1, v1);
  if (u1 < u0 || v1 < v0) return;
  const PixelHits hits = mesh->cast(K, T_world_cam, PixelRect{u0, v0, u1 - u0 + 1, v1 - v0 + 1});
  // The depth tolerance: a fraction of the diameter, or three times ICP's residual where the depth is noisier.
  const double tolerance = std::max(o.mask_depth_tolerance * object.diameter_m, 3 * std::max(0.0, inst.icp_rms_m));
  // The opening below reaches `radius` pixels: the work area is the window grown by one more
  // (clipped to the image), so that it opens exactly as it would on the whole image.
  const int radius = std::max(2, int(std::lround(0.03 * std::sqrt(double(inst.mask_pixels)))));
  const int x0 = std::max(0, u0 - radius - 1), y0 = std::max(0, v0 - radius - 1);
  const int x1 = std::min(W - 1, u1 + radius + 1), y1 = std::min(H - 1, v1 + radius + 1);
  // `drawn`: the posed mesh where the depth image agrees with it. `other`: the network's pixels
  // that the posed mesh does not explain (beyond its silhouette, or where the depth image shows a
  // surface in front of or behind it). Both in work-area coordinates.
  cv::Mat drawn(y1 - y0 + 1, x1 - x0 + 1, CV_8U, cv::Scalar(0)), other(y1 - y0 + 1, x1 - x0 + 1, CV_8U, cv::Scalar(0));
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const float zr = hits.depth[hits.index(u, v)], zo = frame.depth_m.at(u, v);
      const bool network = inst.mask[size_t(v) * W + u];
      // Where depth is missing (a sensor drops it at depth edges and on dark surfaces), the posed mesh decides.
      const bool on = zr > 0 && (!(zo > 0 && std::isfinite(zo)) || std::abs(double(zo) - zr) < tolerance);
      drawn.at<uint8_t>(v - y0, u - x0) = on;
      other.at<uint8_t>(v - y0, u - x0) = network && !on;
    }
  // The network's blur at the silhouette is a band a few pixels wide, which an opening removes; a
  // part the pose does not follow (bent, where no field was kept) is wider, and stays.
  cv::morphologyEx(other, other, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1)));
  inst.unexplained.assign(size_t(W) * H, 0);
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) inst.unexplained[size_t(v) * W + u] = other.at<uint8_t>(v - y0, u - x0);
  // The pose is trusted where the mesh it draws overlaps the network's mask by IoU >= mask_min_agreement.
  // Outside the window both are empty, as is the network's mask.
  int64_t both = 0, on = 0, pixels = 0;
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const bool d = drawn.at<uint8_t>(v - y0, u - x0);
      on += d;
      both += d && inst.mask[size_t(v) * W + u];
      pixels += d || other.at<uint8_t>(v - y0, u - x0);
    }
  const double agreement = double(both) / double(on + inst.mask_pixels - both);
  if (pixels < o.min_pixels || agreement < o.mask_min_agreement) return;
  inst.network_mask = inst.mask;
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) inst.mask[size_t(v) * W + u] = drawn.at<uint8_t>(v - y0, u - x0) || other.at<uint8_t>(v - y0, u - x0);
  inst.mask_pixels = int(pixels);
}

bool removeSupportPlane(InstanceResult& inst, const Frame& frame, double tolerance_m, int min_pixels) {
  const int W = frame.bgr.cols, H = frame.bgr.rows;
  const InstanceBox box = maskBox(inst, W, H);
  if (box.w <= 0 || frame.depth_m.width != W || frame.depth_m.height != H) return false;
  const int x0 = std::max(0, int(std::lround(box.u - box.w))), x1 = std::min(W, int(std::lround(box.u + box.w)) + 1);
  const int y0 = std::max(0, int(std::lround(box.v - box.h))), y1 = std::min(H, int(std::lround(box.v + box.h)) + 1);
  PlaneFit plane;
  try {
    plane = fitTablePlane(frame.depth_m.pixels, frame.camera, Eigen::Vector3d::Zero(), 1, tolerance_m, 0.2, {x0, y0, x1, y1});
  } catch (const Error&) {
    return false;  // no plane holds a fifth of the window: nothing the instance stands on shows
  }
  const Eigen::Vector3d n = plane.plane_cam.head<3>();  // towards the camera
  const double d = plane.plane_cam[3];
  int64_t on_plane = 0, on_plane_outside = 0, off = 0, in_front = 0;
  std::vector<size_t> dropped;
  for (int v = y0; v < y1; ++v)
    for (int u = x0; u < x1; ++u) {
      const float z = frame.depth_m.at(u, v);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const double s = n.dot(double(z) * frame.camera.rayDirection(u, v)) + d;  // > 0: the camera's side
      const size_t i = size_t(v) * W + u;
      const bool mine = inst.mask[i];
      if (std::abs(s) < tolerance_m) ++on_plane, on_plane_outside += !mine;
      if (!mine) continue;
      if (s < tolerance_m) dropped.push_back(i);
      if (std::abs(s) >= tolerance_m) ++off, in_front += s > 0;
    }
  // A face of the object itself (a box seen face on) lies mostly inside the mask, and the rest of
  // the object lies behind it: neither is what the object stands on.
  if (dropped.empty() || 3 * on_plane_outside < on_plane || double(in_front) < 0.8 * double(off)) return false;
  const int64_t left = inst.mask_pixels - int64_t(dropped.size());
  if (left < std::max<int64_t>(min_pixels, inst.mask_pixels / 10)) return false;  // a flat object lying on it
  for (size_t i : dropped) inst.mask[i] = 0;
  return true;
}

InstanceBox maskBox(const InstanceResult& inst, int width, int height) {
  int u0 = width, u1 = -1, v0 = height, v1 = -1;
  for (int v = 0; v < height && !inst.mask.empty(); ++v)
    for (int u = 0; u < width; ++u)
      if (inst.mask[size_t(v) * width + u]) u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  if (u1 < 0) return {inst.object, 0, 0, 0, 0};
  // Pixel-centre coordinates, the size in pixels: a COCO box [u0, v0, u1 - u0 + 1, v1 - v0 + 1].
  return {inst.object, (u0 + u1) / 2.0, (v0 + v1) / 2.0, double(u1 - u0 + 1), double(v1 - v0 + 1)};
}

InstanceResult decodeView(const InstanceView& view, int width, int height, const PoseOptions& o) {
  InstanceResult inst;
  const InstanceBox& box = view.box;
  inst.object = box.object;
  const OutputMaps& maps = view.maps;
  const InputTransform& t = maps.transform();
  const int C = maps.objects();
  // The image pixels whose centres the crop covers.
  const int u0 = std::max(0, int(std::ceil(t.u(-0.5)))), u1 = std::min(width - 1, int(std::floor(t.u(maps.inputWidth() - 0.5))));
  const int v0 = std::max(0, int(std::ceil(t.v(-0.5)))), v1 = std::min(height - 1, int(std::floor(t.v(maps.inputHeight() - 0.5))));
  if (u1 < u0 || v1 < v0) return inst;
  // The crop's own peaks of the object: other instances in the crop keep their pixels.
  const std::vector<Peak> peaks = centrePeaks(maps, box.object, o.centre_threshold);
  size_t own = 0;
  double nearest = 1e300;
  for (size_t k = 0; k < peaks.size(); ++k) {
    const double d = std::hypot(peaks[k].u - box.u, peaks[k].v - box.v);
    if (d < nearest) nearest = d, own = k;
  }
  const int step = samplingStep(t, o);
  std::vector<float> logits(size_t(C) + 1);
  // A model with an instance mask head says which of the object's pixels are the centred
  // instance's: a touching instance of the same object, one segment in the classes, is left out.
  const int instance_channel = o.instance_masks ? maps.instanceChannel() : -1;
  const float instance_logit = float(std::log(o.instance_threshold / (1 - o.instance_threshold)));
  cv::Mat1b object(v1 - v0 + 1, u1 - u0 + 1, uint8_t(0));
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      maps.sample(u, v, 0, C + 1, logits.data());
      if (std::max_element(logits.begin(), logits.end()) - logits.begin() != box.object + 1) continue;
      if (instance_channel >= 0) {
        float own_logit = 0;
        maps.sample(u, v, instance_channel, 1, &own_logit);
        if (own_logit < instance_logit) continue;
      }
      if (peaks.size() > 1 && nearestPeak(peaks, u, v) != own) continue;
      object(v - v0, u - u0) = 1;
    }
  // As Mask R-CNN's masks stay in their box: the mask keeps the connected pieces that reach into
  // the instance's box. A piece wholly outside it is something else the crop shows (clutter the
  // maps class as the object, a neighbour without a peak of its own); an occluded instance's
  // pieces each reach into its box. With no piece in the box, the one nearest its centre stays.
  cv::Mat1i labels;
  const int pieces = cv::connectedComponents(object, labels, 8, CV_32S);
  std::vector<uint8_t> keep(size_t(pieces), 0);
  std::vector<double> nearest_piece(size_t(pieces), 1e300);
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const int l = labels(v - v0, u - u0);
      if (l == 0) continue;
      const double dx = std::max(0.0, std::abs(u - box.u) - box.w / 2), dy = std::max(0.0, std::abs(v - box.v) - box.h / 2);
      if (dx == 0 && dy == 0) keep[size_t(l)] = 1;
      nearest_piece[size_t(l)] = std::min(nearest_piece[size_t(l)], std::hypot(u - box.u, v - box.v));
    }
  if (pieces > 1 && std::find(keep.begin() + 1, keep.end(), 1) == keep.end())
    keep[size_t(std::min_element(nearest_piece.begin() + 1, nearest_piece.end()) - nearest_piece.begin())] = 1;
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      if (!keep[size_t(labels(v - v0, u - u0))]) continue;  // background (label 0) is never kept
      if (inst.mask.empty()) inst.mask.assign(size_t(width) * height, 0);
      inst.mask[size_t(v) * width + u] = 1;
      ++inst.mask_pixels;
      if (u % step == 0 && v % step == 0) inst.pixels.emplace_back(u, v);
    }
  thinToBudget(inst, step, o.max_correspondences);
  return inst;
}

Estimator::Estimator(const fs::path& cmap, const fs::path& onnx, const fs::path& parts_file, const std::string& precision) : model_(readModelFile(cmap)) {
  // An ONNX model file carries the network too: OpenCV DNN runs it, libtorch is not used.
  const fs::path graph = !onnx.empty() ? onnx : cmap.extension() == ".onnx" ? cmap : fs::path();
  if (precision != "fp32" && precision != "bf16") throw InputError("", "--precision", "must be fp32 or bf16, not '" + precision + "'");
  if (precision == "bf16" && !graph.empty()) throw InputError(graph, "--precision", "bf16 is libtorch's; OpenCV DNN runs the ONNX graph in float32");
  network_ = graph.empty() ? openTorchNetwork(model_, precision == "bf16") : openOnnxNetwork(graph, model_);
  parts_ = readParts(parts_file, model_);
  for (const ModelObject& o : model_.objects) {
    normals_.push_back(vertexNormals(o.vertices, o.faces));
    trees_.push_back(std::make_unique<PointKdTree>(o.vertices));
    principal_.push_back(principalAxes(o.vertices));
    casters_.push_back(std::make_unique<RayCaster>());
    casters_.back()->addMesh(o.vertices, o.faces, Pose::Identity());
    casters_.back()->commit();
    const Eigen::Vector3d lo = o.vertices.colwise().minCoeff(), hi = o.vertices.colwise().maxCoeff();
    std::vector<cv::Vec3b> c(size_t(o.vertex_count));
    for (int64_t i = 0; i < o.vertex_count; ++i)
      for (int k = 0; k < 3; ++k) c[size_t(i)][2 - k] = uint8_t(std::lround(255 * (o.vertices(i, k) - lo[k]) / std::max(1e-12, hi[k] - lo[k])));
    colours_.push_back(std::move(c));
  }
}

FrameResult Estimator::run(const Frame& frame, const PoseOptions& o) const {
  double network_ms = 0;
  const Prediction prediction = predict(frame, o, &network_ms);
  FrameResult result = solve(frame, prediction, o);
  result.network_ms += network_ms;  // solve adds the crops it takes while splitting instances
  return result;
}

InstanceView Estimator::cropInstance(const cv::Mat& bgr, const InputTransform& whole_view, const InstanceBox& box, const PoseOptions& o) const {
  const double extent = o.crop_extent > 0 ? o.crop_extent : model_.crop_extent;
  // At most 8x the whole image's scale: a box of a few pixels is a false peak, not an object.
  const int W = model_.input_width, H = model_.input_height;
  ViewTransform view = cropView(box.u, box.v, box.w, box.h, extent, W, H);
  const double max_scale = 8 * whole_view.scale;
  if (view.scale > max_scale) view = {max_scale, (W - 1) / 2.0 - box.u * max_scale, (H - 1) / 2.0 - box.v * max_scale};
  return InstanceView{box, OutputMaps(network_->run(networkInput(bgr, model_, view)), model_, view)};
}

Prediction Estimator::predict(const Frame& frame, const PoseOptions& o, double* ms) const {
  const auto t0 = std::chrono::steady_clock::now();
  const InputTransform whole_view = wholeImageView(frame.bgr, model_);
  const double gain = exposureGain(frame.bgr, o.exposure_target, o.max_exposure_gain);
  const cv::Mat bgr = applyExposureGain(frame.bgr, gain);
  Prediction p{OutputMaps(network_->run(networkInput(bgr, model_, whole_view)), model_, whole_view), {}, gain, bgr};
  if (model_.crop_extent > 0 && o.instance_crops) {
    auto crop = [&](const InstanceBox& box) { return cropInstance(bgr, whole_view, box, o); };
    auto viewOf = [&](const InstanceBox& box) {
      InstanceView view = crop(box);
      // The whole image's box of a small object is coarse (its size head reads a few stride-4
      // cells), so its crop shows it off the size training cropped at. The crop's own mask, at
      // up to 8x the resolution, gives its box again, and the crop is taken again around that
      // (as a cascade's second stage refines a detector's box).
      for (int r = 0; r < o.box_refinements; ++r) {
        const InstanceResult seen = decodeView(view, frame.bgr.cols, frame.bgr.rows, o);
        if (seen.mask_pixels < o.min_pixels) break;
        const InstanceBox refined = maskBox(seen, frame.bgr.cols, frame.bgr.rows);
        const double size = std::max(view.box.w, view.box.h);
        const double change = std::max({std::abs(std::log(std::max(refined.w, refined.h) / size)), std::hypot(refined.u - view.box.u, refined.v - view.box.v) / size});
        if (change < o.box_refinement_tolerance) break;
        view = crop(refined);
      }
      return view;
    };
    for (const InstanceBox& box : instanceBoxes(p.whole, o)) p.views.push_back(viewOf(box));
    // What the whole image classes as an object but no crop's instance holds: an instance the
    // centre head missed (two of one object side by side can peak once) gets a crop of its own.
    if (o.leftover_instances) {
      std::vector<InstanceResult> seen;
      for (const InstanceView& view : p.views) seen.push_back(decodeView(view, frame.bgr.cols, frame.bgr.rows, o));
      for (const InstanceBox& box : leftoverBoxes(p.whole, seen, frame.bgr.cols, frame.bgr.rows, o)) {
        p.views.push_back(viewOf(box));
        p.views.back().leftover = true;
      }
    }
  }
  if (ms) *ms = msSince(t0);
  return p;
}

FrameResult Estimator::solve(const Frame& frame, const Prediction& prediction, const PoseOptions& o) const {
  FrameResult result;
  result.exposure_gain = prediction.exposure_gain;
  const int width = frame.bgr.cols, height = frame.bgr.rows;
  const bool have_depth = o.use_depth && !frame.depth_m.pixels.empty();
  if (!frame.depth_m.pixels.empty() && (frame.depth_m.width != width || frame.depth_m.height != height))
    throw Error("the depth image is " + std::to_string(frame.depth_m.width) + "x" + std::to_string(frame.depth_m.height) + ", the colour image " +
                std::to_string(width) + "x" + std::to_string(height));
  auto t0 = std::chrono::steady_clock::now();

  // Every decoded mask (also those of the split below) without the surface it stands on.
  auto leaveOutSupport = [&](InstanceResult& inst, const InputTransform& t) {
    if (!have_depth || !o.support_plane || o.paper || inst.mask_pixels == 0) return;
    if (removeSupportPlane(inst, frame, o.mask_depth_tolerance * model_.objects[size_t(inst.object)].diameter_m, o.min_pixels))
      resample(inst, width, height, t, o);
  };
  if (prediction.views.empty()) {
    result.instances = decodeInstances(prediction.whole, width, height, o);
    for (InstanceResult& inst : result.instances) leaveOutSupport(inst, prediction.whole.transform());
  } else {
    // One instance per view; a view whose instance another view already holds is dropped: two
    // peaks on one object (mask IoU > 0.5 with a larger instance), or a leftover crop of a piece
    // of one (more than half of its mask inside a larger instance's).
    std::vector<InstanceResult> found;
    for (size_t k = 0; k < prediction.views.size(); ++k) {
      InstanceResult inst = decodeView(prediction.views[k], width, height, o);
      leaveOutSupport(inst, prediction.views[k].maps.transform());
      if (inst.mask_pixels < o.min_pixels || inst.pixels.size() < 3) continue;
      inst.view = int(k);
      found.push_back(std::move(inst));
    }
    std::sort(found.begin(), found.end(), [](const InstanceResult& a, const InstanceResult& b) { return a.mask_pixels > b.mask_pixels; });
    for (InstanceResult& inst : found) {
      const bool leftover = prediction.views[size_t(inst.view)].leftover;
      bool duplicate = false;
      for (const InstanceResult& kept : result.instances) {
        if (kept.object != inst.object) continue;
        int64_t both = 0;
        for (size_t i = 0; i < inst.mask.size(); ++i) both += inst.mask[i] & kept.mask[i];
        duplicate = duplicate || both > 0.5 * double(inst.mask_pixels + kept.mask_pixels - both) || (leftover && both > 0.5 * double(inst.mask_pixels));
      }
      if (!duplicate) result.instances.push_back(std::move(inst));
    }
  }
  result.decode_ms = msSince(t0);
  const int D = model_.embedding_dim;

  std::deque<InstanceView> split_views;  // views cropped while splitting (below); their `view` indices continue Prediction::views'
  auto solveInstance = [&](InstanceResult& inst) {
    const ModelObject& object = model_.objects[size_t(inst.object)];
    const size_t predicted = prediction.views.size();
    const OutputMaps& maps = inst.view < 0                     ? prediction.whole
                             : size_t(inst.view) < predicted ? prediction.views[size_t(inst.view)].maps
                                                               : split_views[size_t(inst.view) - predicted].maps;
    inst.view_scale = maps.transform().scale;
    // Step 1: the top-K vertices of every sampled pixel's unit embedding.
    t0 = std::chrono::steady_clock::now();
    const int64_t P = int64_t(inst.pixels.size());
    std::vector<float> queries(size_t(P) * D);
    for (int64_t p = 0; p < P; ++p) {
      float* e = queries.data() + p * D;
      maps.sample(inst.pixels[size_t(p)].x(), inst.pixels[size_t(p)].y(), maps.embeddingChannel(), D, e);
      float n = 0;
      for (int d = 0; d < D; ++d) n += e[d] * e[d];
      n = std::max(1e-6f, std::sqrt(n));
      for (int d = 0; d < D; ++d) e[d] /= n;
    }
    const int K = std::clamp(o.top_k, 1, int(object.vertex_count));
    std::vector<int32_t> index(size_t(P) * K);
    std::vector<float> distance(size_t(P) * K);
    topKNearest(queries.data(), P, object.embeddings.data(), object.vertex_count, D, K, index.data(), distance.data());
    inst.pixel_vertex.resize(size_t(P));
    for (int64_t p = 0; p < P; ++p) inst.pixel_vertex[size_t(p)] = index[size_t(p) * K];
    result.matching_ms += msSince(t0);

    t0 = std::chrono::steady_clock::now();
    // Steps 2-3: the masks M0, M1 and, per kept pixel, its observed point and model point.
    std::vector<Eigen::Vector3d> observed, model_pts, mirror_pts;
    std::vector<Eigen::Vector2d> pixel_xy;
    std::vector<int32_t> match_vertex;  // nearest kept candidate (default) per correspondence
    std::vector<std::vector<int32_t>> kept_candidates;
    std::vector<float> sorted(static_cast<size_t>(K));
    for (int64_t p = 0; p < P; ++p) {
      const Eigen::Vector2i px = inst.pixels[size_t(p)];
      double z = 0;
      if (have_depth) {
        z = frame.depth_m.at(px.x(), px.y());
        if (!(z > 0) || !std::isfinite(z)) continue;
      }
      const float* dist = distance.data() + p * K;
      std::copy_n(dist, K, sorted.begin());
      std::nth_element(sorted.begin(), sorted.begin() + K / 2, sorted.end());
      const float median = sorted[size_t(K / 2)];
      // The paper's masks M0 and M1 decide which candidates count; the default method takes each
      // pixel's nearest vertex and leaves outliers to RANSAC (distances depend on the training's
      // temperature, so a fixed theta0 is a per-model tuning knob).
      std::vector<int32_t> kept;
      for (int k = 0; k < K; ++k)
        if (!o.paper || (dist[k] < o.theta0 && dist[k] - median < o.theta1)) kept.push_back(index[size_t(p) * K + k]);
      if (kept.empty()) continue;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int32_t v : kept) mean += object.vertices.row(v).transpose();
      mean /= double(kept.size());
      const int32_t nearest = kept.front();
      if (o.paper) model_pts.push_back(mean);
      else model_pts.push_back(object.vertices.row(nearest).transpose());
      if (!object.symmetry.empty()) mirror_pts.push_back(object.vertices.row(object.symmetry[size_t(nearest)]).transpose());
      observed.push_back(have_depth ? Eigen::Vector3d(z * frame.camera.rayDirection(px.x(), px.y())) : Eigen::Vector3d::Zero());
      pixel_xy.emplace_back(px.x(), px.y());
      match_vertex.push_back(nearest);
      kept_candidates.push_back(std::move(kept));
    }
    inst.correspondences = int(model_pts.size());
    inst.rgb_only = !have_depth;
    const double threshold = o.inlier_fraction * object.diameter_m;
    // The instance's depth points (ICP and the deformation field's check both use them).
    std::vector<Eigen::Vector3d> cloud;
    auto depthPoints = [&]() -> const std::vector<Eigen::Vector3d>& {
      if (cloud.empty()) cloud = depthCloud(inst, frame);
      return cloud;
    };
    std::vector<int> inliers;
    bool use_mirror = false;
    if (inst.correspondences >= 3) {
      const Points M = toPoints(model_pts), X = toPoints(observed);
      if (!have_depth) {
        // RGB only: PnP on pixel -> vertex pairs (the mirrored set tried as well).
        inst.rgb_only = true;
        inst.method = "pnp";
        PnpResult best = ransacPnp(M, pixel_xy, frame.camera, o.pnp_reprojection_px, o.ransac_iterations, o.seed);
        if (o.mirror && !mirror_pts.empty()) {
          PnpResult m = ransacPnp(toPoints(mirror_pts), pixel_xy, frame.camera, o.pnp_reprojection_px, o.ransac_iterations, o.seed);
          if (m.ok && (!best.ok || m.inliers.size() > best.inliers.size())) best = m, use_mirror = true;
        }
        if (best.ok) {
          inst.ok = true;
          inst.T_cam_obj = best.T;
          inliers = best.inliers;
          inst.rms_px = best.rms_px;
        }
      } else if (o.paper) {
        inst.method = "paper";
        Pose T;
        if (fitRigid(M, X, T)) {
          inst.ok = true;
          inst.T_cam_obj = T;
          countInliers(M, X, T, threshold * threshold, &inliers);
          double s = 0;
          for (int i = 0; i < inst.correspondences; ++i) s += (T * Eigen::Vector3d(M.col(i)) - X.col(i)).squaredNorm();
          inst.rms_m = std::sqrt(s / inst.correspondences);
        }
      } else {
        inst.method = "ransac";
        RansacOptions ro;
        ro.inlier_threshold_m = threshold;
        ro.max_iterations = o.ransac_iterations;
        ro.seed = o.seed;
        const RansacResult best = ransacRigidOrMirror(M, o.mirror ? toPoints(mirror_pts) : Points(3, 0), X, ro, &use_mirror);
        if (best.ok) {
          inst.ok = true;
          inst.T_cam_obj = best.T;
          inliers = best.inliers;
          inst.rms_m = best.rms_m;
          if (o.icp) {
            IcpOptions io;
            io.max_distance_m = 2 * threshold;
            int pairs = 0;
            double rms = 0;
            const Pose refined = refineIcp(object.vertices, normals_[size_t(inst.object)], *trees_[size_t(inst.object)], toPoints(depthPoints()), inst.T_cam_obj, io, &rms, &pairs);
            // Keep the refinement only when it did not wander off (it must keep most of its pairs).
            if (pairs >= int(0.5 * double(depthPoints().size())) && (refined.translation() - inst.T_cam_obj.translation()).norm() < 2 * threshold) {
              inst.T_cam_obj = refined;
              inst.icp_rms_m = rms;
              inst.method = "ransac+icp";
            }
          }
        }
      }
    }
    // The turn check (pose.hpp): a pose the wrong way round, seen through by the depth image.
    if (inst.ok && o.turn_check && o.icp && have_depth && !o.paper && !depthPoints().empty()) {
      const TurnCheck turn = checkTurns(inst.T_cam_obj, object.vertices, normals_[size_t(inst.object)], *trees_[size_t(inst.object)],
                                        principal_[size_t(inst.object)], depthPoints(), frame.depth_m, frame.camera, object.diameter_m, threshold,
                                        o.turn_margin);
      inst.turn_on_surface = turn.on_surface;
      inst.turn_seen_through = turn.seen_through;
      inst.turned = turn.turned;
      if (turn.turned >= 0) {
        inst.T_cam_obj = turn.T;
        inst.method += "+turn";
        // Its inliers among the matches (fewer than the pose the matches chose: the depth overrode them).
        countInliers(toPoints(use_mirror ? mirror_pts : model_pts), toPoints(observed), turn.T, threshold * threshold, &inliers);
      }
    }
    inst.mirrored = use_mirror;
    inst.inliers = int(inliers.size());
    inst.score = inst.correspondences > 0 ? double(inst.inliers) / inst.correspondences : 0;

    // A deformed object: where the rigid pose leaves many matches unexplained, a field of local
    // rigid fits says where each region of the mesh went (parts and grasps follow it).
    Vertices deformed_cam;  // the mesh as the field places it (camera frame), when one is kept
    if (inst.ok && o.deformation && !o.paper && !inst.rgb_only) {
      const std::vector<Eigen::Vector3d>& m = use_mirror ? mirror_pts : model_pts;
      DeformationOptions dopt;
      dopt.seed = o.seed + 2;
      const DeformationFit fit = fitDeformation(m, observed, inst.T_cam_obj, object.vertices, object.diameter_m, threshold, dopt);
      inst.deformation_inliers = fit.inliers;
      inst.rigid_inliers = fit.rigid_inliers;
      if (!fit.field.empty()) {
        // The matches are the network's word; the depth image is the camera's. The field is kept
        // only if its mesh also lies on clearly more of the instance's depth points than the rigid
        // pose's mesh does (wrong but mutually consistent matches move regions off the surface).
        auto on_surface = [&](const PointKdTree& tree, const Pose& T) {
          int n = 0;
          double d2 = 0;
          for (const Eigen::Vector3d& p : depthPoints()) {
            tree.nearest(T * p, &d2);
            n += d2 < 0.25 * threshold * threshold;
          }
          return n;
        };
        Vertices field_cam = fit.field.apply(object.vertices);
        inst.depth_agreement_rigid = on_surface(*trees_[size_t(inst.object)], inst.T_cam_obj.inverse());
        inst.depth_agreement_deformed = on_surface(PointKdTree(field_cam), Pose::Identity());
        if (inst.depth_agreement_deformed > inst.depth_agreement_rigid + std::max(10.0, 0.03 * double(depthPoints().size()))) {
          inst.deformation = fit.field;
          deformed_cam = std::move(field_cam);
        }
      }
    }

    // Step 5: part poses from the matches whose vertices lie in each part.
    for (const Part& part : parts_[size_t(inst.object)]) {
      PartResult pr;
      pr.name = part.name;
      auto in_part = [&](int32_t v) { return std::binary_search(part.vertices.begin(), part.vertices.end(), v); };
      std::vector<Eigen::Vector3d> pm, px3;
      std::vector<Eigen::Vector2d> pxy;
      for (size_t i = 0; i < match_vertex.size(); ++i) {
        if (o.paper) {
          Eigen::Vector3d mean = Eigen::Vector3d::Zero();
          int n = 0;
          for (int32_t v : kept_candidates[i])
            if (in_part(v)) mean += object.vertices.row(v).transpose(), ++n;
          if (n == 0) continue;
          pm.push_back(mean / n);
        } else {
          const int32_t v = use_mirror ? object.symmetry[size_t(match_vertex[i])] : match_vertex[i];
          if (!in_part(v)) continue;
          pm.push_back(object.vertices.row(v).transpose());
        }
        px3.push_back(observed[i]);
        pxy.push_back(pixel_xy[i]);
      }
      pr.correspondences = int(pm.size());
      pr.visible = inst.ok && pr.correspondences >= o.part_min_correspondences;
      Pose fitted = inst.T_cam_obj;  // what carries the part's centroid into the camera frame
      if (pr.visible) {
        const Points M = toPoints(pm), X = toPoints(px3);
        // Matches of the part explained by pose T: within the 3D threshold, or the reprojection
        // threshold without depth.
        auto explained = [&](const Pose& T) {
          int n = 0;
          for (int i = 0; i < pr.correspondences; ++i)
            n += inst.rgb_only ? (frame.camera.project(T * pm[size_t(i)]) - pxy[size_t(i)]).norm() < o.pnp_reprojection_px
                               : (T * pm[size_t(i)] - px3[size_t(i)]).norm() < threshold;
          return n;
        };
        bool own_fit = false;
        Pose own = inst.T_cam_obj;
        if (inst.rgb_only) {
          const PnpResult r = ransacPnp(M, pxy, frame.camera, o.pnp_reprojection_px, o.ransac_iterations, o.seed + 1);
          if (r.ok) own = r.T, own_fit = true;
        } else if (o.paper) {
          own_fit = fitRigid(M, X, own);
        } else {
          RansacOptions ro;
          ro.inlier_threshold_m = threshold;
          ro.max_iterations = o.ransac_iterations;
          ro.seed = o.seed + 1;
          const RansacResult r = ransacRigid(M, X, ro);
          if (r.ok) own = r.T, own_fit = true;
        }
        if (own_fit) {
          pr.inliers = o.paper ? pr.correspondences : explained(own);
          const int by_object = explained(inst.T_cam_obj);
          // The paper always takes the part's own fit. The default prefers the object's pose (fitted
          // to many more matches, and refined against depth) unless the part's own fit explains
          // clearly more of its matches: then the part has moved relative to the object (a bent
          // limb of a deformed object).
          // Without depth a part's own PnP fit is ill-conditioned (a small patch's distance is
          // barely constrained by its pixels): it is reported, never used for the origin.
          pr.articulated = o.paper || (!inst.rgb_only && pr.inliers > int(1.5 * by_object) + 3);
          if (pr.articulated) fitted = own;
          std::vector<Eigen::Vector3d> in;
          for (int i = 0; i < pr.correspondences; ++i)
            if (o.paper || (own * pm[size_t(i)] - px3[size_t(i)]).norm() < threshold || inst.rgb_only) in.push_back(pm[size_t(i)]);
          pr.has_fitted_rotation = !o.paper && wellSpread(toPoints(in), 0.05 * object.diameter_m);
          pr.R_fitted = own.linear();
        }
      }
      // Origin: the part's centroid carried by the chosen fit (by the deformation field where the
      // object is deformed); orientation: the object's, as in the paper (its own fitted rotation is
      // reported beside it).
      pr.T_cam_part.linear() = inst.T_cam_obj.linear();
      if (!inst.deformation.empty() && !pr.articulated) {
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (int32_t v : part.vertices) c += deformed_cam.row(v).transpose();
        pr.T_cam_part.translation() = c / double(part.vertices.size());
      } else {
        pr.T_cam_part.translation() = fitted * part.centroid;
      }
      // A part no pixel matched is either hidden (behind the object, or other things) or not
      // where the pose puts it. The depth image tells the two apart: where it shows a surface
      // clearly behind the part's posed vertices, and nowhere near (10% of the diameter) in
      // front of them, the camera sees through the place the part was put. The margin keeps a
      // part that is a little off at the object's silhouette from counting as absent (missing
      // depth says nothing).
      if (!pr.visible && inst.ok && have_depth) {
        const size_t stride = std::max<size_t>(1, part.vertices.size() / 200);
        std::vector<Eigen::Vector3d> posed_part;
        for (size_t k = 0; k < part.vertices.size(); k += stride) {
          const int32_t v = part.vertices[k];
          posed_part.push_back(inst.deformation.empty() ? Eigen::Vector3d(fitted * Eigen::Vector3d(object.vertices.row(v).transpose()))
                                                        : Eigen::Vector3d(deformed_cam.row(v).transpose()));
        }
        const SeenThrough st = seenThrough(posed_part, frame.depth_m, frame.camera, 0.1 * object.diameter_m, threshold);
        pr.depth_checked = st.checked;
        pr.seen_through = st.fraction();
      }
      inst.parts.push_back(pr);
    }
    if (inst.ok && have_depth && o.mask_from_pose && !o.paper)
      redrawMaskFromPose(inst, frame, object, *casters_[size_t(inst.object)], deformed_cam, o);
    result.pose_ms += msSince(t0);
  };
  for (InstanceResult& inst : result.instances) solveInstance(inst);

  // Two instances of one object that touch or overlap often give one centre peak, and the crop's
  // segmentation (per object, not per instance) one mask: the pose then explains one of them and
  // leaves the other's pixels unexplained. The largest unexplained piece is cropped again (a
  // network pass centred on it, as a cascade re-crops a detection) and becomes an instance of its
  // own where its pose is trusted (its mask drawn from it, within the depth image) and lies away
  // from the first's; the first is then posed again without the second's pixels. A part that bent
  // away from the pose is not split off where a deformation field followed it (its pixels are
  // explained) or where its own pose does not lie on the depth image as a whole object would.
  if (o.split_instances && have_depth && o.mask_from_pose && !o.paper && !prediction.views.empty()) {
    const cv::Mat& bgr = prediction.bgr;
    const InputTransform whole_view = prediction.whole.transform();
    const size_t first_round = result.instances.size();
    for (size_t i = 0; i < first_round; ++i) {
      const InstanceResult& a = result.instances[i];
      if (!a.ok || a.unexplained.empty() || a.view < 0) continue;
      cv::Mat1b unexplained(height, width);
      std::copy(a.unexplained.begin(), a.unexplained.end(), unexplained.begin());
      cv::Mat1i labels, stats;
      cv::Mat1d centroids;
      const int n = cv::connectedComponentsWithStats(unexplained, labels, stats, centroids, 8, CV_32S);
      int largest = 0;
      for (int l = 1; l < n; ++l)
        if (largest == 0 || stats(l, cv::CC_STAT_AREA) > stats(largest, cv::CC_STAT_AREA)) largest = l;
      if (largest == 0 || stats(largest, cv::CC_STAT_AREA) < std::max(4 * o.min_pixels, int(o.split_min_share * a.mask_pixels))) continue;
      const InstanceBox piece{a.object, stats(largest, cv::CC_STAT_LEFT) + (stats(largest, cv::CC_STAT_WIDTH) - 1) / 2.0,
                              stats(largest, cv::CC_STAT_TOP) + (stats(largest, cv::CC_STAT_HEIGHT) - 1) / 2.0,
                              double(stats(largest, cv::CC_STAT_WIDTH)), double(stats(largest, cv::CC_STAT_HEIGHT))};
      const auto tn = std::chrono::steady_clock::now();
      InstanceView view = cropInstance(bgr, whole_view, piece, o);
      result.network_ms += msSince(tn);
      // The second instance: the new crop's mask without what the first's pose explains.
      const std::vector<uint8_t>& network = a.network_mask.empty() ? a.mask : a.network_mask;
      InstanceResult b = decodeView(view, width, height, o);
      if (b.mask.empty()) continue;
      for (size_t k = 0; k < b.mask.size(); ++k)
        if (network[k] && !a.unexplained[k]) b.mask[k] = 0;  // explained by the first's pose
      resample(b, width, height, view.maps.transform(), o);
      leaveOutSupport(b, view.maps.transform());
      if (b.mask_pixels < o.min_pixels || b.pixels.size() < 3) continue;
      b.view = int(prediction.views.size() + split_views.size());
      split_views.push_back(std::move(view));
      solveInstance(b);
      const double d = model_.objects[size_t(a.object)].diameter_m;
      const bool trusted = b.ok && !b.network_mask.empty() && b.inliers >= 20 &&
                           (b.T_cam_obj.translation() - a.T_cam_obj.translation()).norm() > o.split_min_distance * d;
      if (!trusted) continue;
      // The first instance again, from its own view's pixels that the second does not hold.
      InstanceResult rest;
      rest.object = a.object;
      rest.view = a.view;
      rest.mask.assign(size_t(width) * height, 0);
      for (size_t k = 0; k < rest.mask.size(); ++k) rest.mask[k] = network[k] && !b.mask[k];
      resample(rest, width, height, prediction.views[size_t(a.view)].maps.transform(), o);
      if (rest.mask_pixels < o.min_pixels || rest.pixels.size() < 3) continue;
      solveInstance(rest);
      if (!rest.ok) continue;
      result.instances[i] = std::move(rest);
      result.instances.push_back(std::move(b));
      result.instances.back().split = true;
    }
  }
  return result;
}

void writeOverlay(const fs::path& png, const Frame& frame, const FrameResult& result, const Estimator& estimator) {
  const int W = frame.bgr.cols, H = frame.bgr.rows;
  cv::Mat masks = frame.bgr.clone(), canon(H, W, CV_8UC3, cv::Scalar(40, 40, 40)), axes = frame.bgr.clone();
  const cv::Scalar palette[] = {{60, 200, 60}, {200, 120, 40}, {40, 120, 220}, {200, 60, 200}, {60, 200, 220}};
  for (size_t k = 0; k < result.instances.size(); ++k) {
    const InstanceResult& inst = result.instances[k];
    const cv::Scalar c = palette[k % 5];
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u)
        if (inst.mask[size_t(v) * W + u]) {
          cv::Vec3b& p = masks.at<cv::Vec3b>(v, u);
          for (int ch = 0; ch < 3; ++ch) p[ch] = uint8_t(0.45 * p[ch] + 0.55 * c[ch]);
        }
    const auto& colours = estimator.vertexColours(inst.object);
    const int r = std::max(1, int(std::lround(W / 640.0 * 2)));
    for (size_t i = 0; i < inst.pixels.size(); ++i) {
      const Eigen::Vector2i px = inst.pixels[i];
      cv::rectangle(canon, cv::Point(px.x() - r / 2, px.y() - r / 2), cv::Point(px.x() + r - r / 2, px.y() + r - r / 2),
                    cv::Scalar(colours[size_t(inst.pixel_vertex[i])]), cv::FILLED);
    }
    if (!inst.ok) continue;
    const double d = estimator.model().objects[size_t(inst.object)].diameter_m;
    auto draw_axes = [&](const Pose& T, double length, int thickness) {
      const Eigen::Vector3d o = T.translation();
      if (o.z() <= 1e-3) return;
      const Eigen::Vector2d p0 = frame.camera.project(o);
      const cv::Scalar colour[3] = {{0, 0, 255}, {0, 200, 0}, {255, 0, 0}};  // x red, y green, z blue (BGR)
      for (int a = 0; a < 3; ++a) {
        const Eigen::Vector3d e = o + length * T.linear().col(a);
        if (e.z() <= 1e-3) continue;
        const Eigen::Vector2d p1 = frame.camera.project(e);
        cv::line(axes, cv::Point2d(p0.x(), p0.y()), cv::Point2d(p1.x(), p1.y()), colour[a], thickness, cv::LINE_AA);
      }
    };
    draw_axes(inst.T_cam_obj, 0.3 * d, std::max(1, W / 320));
    for (const PartResult& part : inst.parts) {
      draw_axes(part.T_cam_part, 0.1 * d, 1);
      const Eigen::Vector3d o = part.T_cam_part.translation();
      if (o.z() > 1e-3) {
        const Eigen::Vector2d p = frame.camera.project(o);
        cv::circle(axes, cv::Point2d(p.x(), p.y()), 3, part.visible ? cv::Scalar(0, 255, 255) : cv::Scalar(128, 128, 128), cv::FILLED);
      }
    }
  }
  cv::Mat row;
  cv::hconcat(std::vector<cv::Mat>{masks, canon, axes}, row);
  writeBgrPng(png, row);
}

void writeBgrPng(const fs::path& png, const cv::Mat& bgr) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", bgr, bytes)) throw Error("cannot encode " + png.string());
  writeFileAtomic(png, std::string(bytes.begin(), bytes.end()));
}

}  // namespace canomap::inference
