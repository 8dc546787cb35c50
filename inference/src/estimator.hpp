// One RGB(-D) frame -> instances with their masks, canonical maps, object and part poses.
// Algorithm 1 of the paper (--paper) and the default method that goes beyond it (RANSAC,
// mirror test, ICP against depth, fitted part orientations, PnP without depth): docs/inference.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "canomap/annotator/raycast.hpp"
#include "canomap/core/camera.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/kdtree.hpp"
#include "canomap/inference/deformation.hpp"
#include "canomap/inference/infer.hpp"
#include "network.hpp"

namespace canomap::inference {

struct Part {
  std::string name;
  std::vector<int32_t> vertices;  // canonical vertex ids, ascending
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // of the part's vertices (the part frame's origin)
};
// parts.json (DESIGN.md), checked against the model's objects: parts[o] for object o.
std::vector<std::vector<Part>> readParts(const std::filesystem::path& file, const ModelFile& model);

struct Frame {
  cv::Mat bgr;              // 8-bit colour image
  Plane<float> depth_m;     // same size, metres, 0 = no reading; empty for RGB-only input
  CameraIntrinsics camera;  // of this image's resolution
};

struct PartResult {
  std::string name;
  Pose T_cam_part = Pose::Identity();  // origin: the part's centroid; orientation: the object's
  bool visible = false;                // enough pixels matched into the part (else: occluded or out of view)
  int correspondences = 0;             // pixels matched into the part
  int inliers = 0;                     // of its own fit
  bool articulated = false;            // its own fit explains clearly more of its matches than the object's pose
  bool has_fitted_rotation = false;    // the part's correspondences are spread enough to orient it
  // Not visible parts: of its posed vertices that project onto valid depth (depth_checked), the
  // fraction where the depth image shows a surface clearly (the inlier threshold) behind them.
  int depth_checked = 0;
  double seen_through = 0;
  Eigen::Matrix3d R_fitted = Eigen::Matrix3d::Identity();
};

struct InstanceResult {
  int object = 0;  // index into the model's objects
  bool ok = false;  // a pose was found
  Pose T_cam_obj = Pose::Identity();
  std::string method;  // paper | ransac | ransac+icp | pnp
  bool rgb_only = false;
  bool mirrored = false;  // the symmetry-mapped correspondences fitted better
  int correspondences = 0, inliers = 0;
  double rms_m = 0, rms_px = 0, score = 0;
  double icp_rms_m = -1;
  int mask_pixels = 0;
  std::vector<uint8_t> mask;  // image-sized, 1 inside the instance
  // The network's own mask where PoseOptions::mask_from_pose redrew `mask` (else empty: `mask` is it).
  std::vector<uint8_t> network_mask;
  // The sampled pixels and their nearest vertex (as matched, before any mirror), for overlays
  // and correspondence metrics.
  std::vector<Eigen::Vector2i> pixels;
  std::vector<int32_t> pixel_vertex;
  std::vector<PartResult> parts;
  // Where the object is deformed (empty: rigid, T_cam_obj says where every vertex is), and the
  // matches explained by the field and by the rigid pose when it was fitted.
  DeformationField deformation;
  int deformation_inliers = 0, rigid_inliers = 0;
  // Depth points of the instance within half the inlier threshold of the mesh, rigid and as the
  // field deforms it (when a field was fitted).
  int depth_agreement_rigid = 0, depth_agreement_deformed = 0;
  // The turn check (PoseOptions::turn_check): per hypothesis (the pose, then its half-turns about
  // the object's principal axes 0, 1, 2, each refined by ICP) the fraction of the instance's depth
  // points on the mesh and the fraction of the mesh the depth image sees through; `turned` is the
  // axis whose half-turn replaced the pose (-1: none). Empty when it did not run.
  std::vector<double> turn_on_surface, turn_seen_through;
  int turned = -1;
  int view = -1;  // the Prediction::views entry its mask and canonical map came from (-1: the whole image)
  bool split = false;  // split off another instance's mask: what that instance's pose left unexplained
  // mask_from_pose: the network's pixels the posed mesh does not explain, in pieces wider than the
  // network's blur at a silhouette (image-sized; empty where no mask was drawn from a pose).
  std::vector<uint8_t> unexplained;
  double view_scale = 0;  // network input pixels per image pixel of that view
};

struct FrameResult {
  std::vector<InstanceResult> instances;
  double network_ms = 0, decode_ms = 0, matching_ms = 0, pose_ms = 0;  // decode: masks and instances from the maps
  double exposure_gain = 1;  // auto-exposure's gain in linear light (PoseOptions::exposure_target; 1: none)
};

// Masks and instances of a frame (width x height) from the network's maps: the class of every
// pixel, instances of an object at its centre heatmap's peaks, the sampled pixels of each.
std::vector<InstanceResult> decodeInstances(const OutputMaps& maps, int width, int height, const PoseOptions& options);

// One instance seen through its own crop (a model trained on crops): the whole image's maps
// found its box, and the network's maps of the crop give its mask and canonical map.
struct InstanceBox {
  int object = 0;
  double u = 0, v = 0, w = 0, h = 0;  // image pixels: centre and size
};
struct InstanceView {
  InstanceBox box;  // what it was cropped around
  OutputMaps maps;  // the network's maps of the crop
  bool leftover = false;  // cropped around foreground no other view's instance held (leftoverBoxes)
};
struct Prediction {
  OutputMaps whole;
  std::vector<InstanceView> views;  // empty: one pass (instances decoded from `whole`)
  double exposure_gain = 1;         // auto-exposure's gain on the frame the network saw (1: none)
  cv::Mat bgr;                      // that frame, after the gain (the instance split crops it again)
};
// The boxes inference crops around: per object, its centre peaks in the whole image's maps (or,
// with none, the extent of its pixels).
std::vector<InstanceBox> instanceBoxes(const OutputMaps& whole, const PoseOptions& options);
// The instance of a view: the pixels of the crop its maps class as the object and assign to the
// peak nearest the crop's centre; the mask is sampled at every image pixel the crop covers.
// Empty (mask_pixels 0) when the crop shows none.
InstanceResult decodeView(const InstanceView& view, int width, int height, const PoseOptions& options);
// Boxes of what the whole image's maps class as an object but no instance of it in `seen` holds:
// connected pieces of map cells of at least a quarter of its instances' median size (and 4x
// min_pixels), for objects with at least one instance.
std::vector<InstanceBox> leftoverBoxes(const OutputMaps& whole, const std::vector<InstanceResult>& seen, int width, int height, const PoseOptions& options);
// The box of an instance's mask (as the training crops' COCO boxes: the visible pixels' extent).
InstanceBox maskBox(const InstanceResult& instance, int width, int height);
// PoseOptions::support_plane: drops from the instance's mask its pixels on (within `tolerance_m`)
// or behind the plane it stands on, where the depth around the mask shows one. Returns whether it
// did (its `pixels` are then stale: resample them).
bool removeSupportPlane(InstanceResult& instance, const Frame& frame, double tolerance_m, int min_pixels);

// PoseOptions::mask_from_pose on an instance with a pose and a frame with depth: its mask becomes
// the pixels where the posed mesh lies on the depth image, plus the network's pixels the mesh does
// not explain in pieces wider than the network's blur at a silhouette (a part the pose does not
// follow); `network_mask` keeps the network's. Left as it is where the two overlap by IoU under
// options.mask_min_agreement. `caster`: the object's mesh in the object frame; `deformed_cam`: the
// mesh as a kept deformation field places it (camera frame; no rows: the rigid pose).
void redrawMaskFromPose(InstanceResult& instance, const Frame& frame, const ModelObject& object, const RayCaster& caster, const Vertices& deformed_cam,
                        const PoseOptions& options);

class Estimator {
 public:
  // `onnx` empty: the network runs on libtorch from the model file. `precision`: that network's
  // arithmetic, "fp32" or "bf16" (CPU autocast); the ONNX path runs float32 only.
  Estimator(const std::filesystem::path& cmap, const std::filesystem::path& onnx, const std::filesystem::path& parts, const std::string& precision = "fp32");
  FrameResult run(const Frame& frame, const PoseOptions& options) const;  // predict, then solve
  // The network's maps for a frame (*ms: its time): the whole image, then, for a model trained on
  // crops (unless options.instance_crops is off), each instance's crop. Then the instances and
  // poses from them: eval solves one prediction with several PoseOptions.
  Prediction predict(const Frame& frame, const PoseOptions& options, double* ms = nullptr) const;
  FrameResult solve(const Frame& frame, const Prediction& prediction, const PoseOptions& options) const;
  const ModelFile& model() const { return model_; }
  const std::vector<std::vector<Part>>& parts() const { return parts_; }
  void setParts(std::vector<std::vector<Part>> parts) { parts_ = std::move(parts); }
  std::string backend() const { return network_->name(); }
  // A colour per canonical vertex of object o (its position in the object's box as RGB): a
  // surface point keeps its colour in every view.
  const std::vector<cv::Vec3b>& vertexColours(int o) const { return colours_[size_t(o)]; }

 private:
  ModelFile model_;
  std::unique_ptr<Network> network_;
  std::vector<std::vector<Part>> parts_;
  std::vector<Vertices> normals_;
  std::vector<std::unique_ptr<PointKdTree>> trees_;  // over each object's canonical vertices (ICP)
  std::vector<Pose> principal_;  // per object: its centroid and principal axes (the turn check's half-turns)
  std::vector<std::unique_ptr<RayCaster>> casters_;  // per object: its mesh in the object frame (masks from poses)
  std::vector<std::vector<cv::Vec3b>> colours_;
  // A network pass on the crop around `box` (bgr: the frame after auto-exposure).
  InstanceView cropInstance(const cv::Mat& bgr, const InputTransform& whole_view, const InstanceBox& box, const PoseOptions& options) const;
};

// An 8-bit BGR image as PNG, atomically.
void writeBgrPng(const std::filesystem::path& png, const cv::Mat& bgr);

// The side-by-side PNG of --viz: predicted masks, canonical map colours, object and part axes.
void writeOverlay(const std::filesystem::path& png, const Frame& frame, const FrameResult& result, const Estimator& estimator);

}  // namespace canomap::inference
