// How a deformed object lies in one image: rigid transforms at nodes spread over its mesh, blended
// per vertex (an embedded deformation in the manner of Sumner et al. 2007). Each node takes the
// rigid motion that explains most of the matches near it, of the object's pose and the motions
// that sequential RANSAC finds in the matches it leaves unexplained (a bent limb). Where a region of
// the object has no match of its own (a bent head hidden behind the shell), it moves with the
// nearest region that has; where the object's rigid pose explains the matches, the field is not
// used. `canomap infer` writes it per instance; `canomap grasp` and `eval --grasp` plan on the
// mesh it gives.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "canomap/core/camera.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap {

struct DeformationField {
  std::vector<Eigen::Vector3d> nodes;  // object frame (canonical mesh)
  std::vector<Pose> T_cam_node;        // per node: object frame -> camera
  double sigma_m = 0;                  // Gaussian blending width over object-frame distance
  bool empty() const { return nodes.empty(); }
  // A point of the object frame carried into the camera frame.
  Eigen::Vector3d apply(const Eigen::Vector3d& object_point) const;
  // Every row (object frame) carried into the camera frame.
  Vertices apply(const Vertices& object_frame) const;
  // The mesh as deformed, expressed in the object's rigid frame (T_cam_obj^-1 after the field):
  // what a grasp planner poses with T_cam_obj. An empty field returns the mesh as it is.
  Vertices shapeInObjectFrame(const Vertices& object_frame, const Pose& T_cam_obj) const;
};

struct DeformationOptions {
  int nodes = 24;                // farthest-point samples of the mesh
  double sigma_fraction = 0.12;  // fit and blending width as a fraction of the diameter
  int max_motions = 3;           // the rigid pose and up to two more rigid motions (sequential RANSAC)
  int iterations = 1000;         // RANSAC samples per motion
  // A node takes another motion than the object's pose only where that one explains this much
  // more of the nearby matches (by weight).
  double min_gain = 1.2;
  // A motion rotated less than min_bend_deg from the object's pose is that pose up to noise;
  // one rotated more than max_bend_deg is not a bend.
  double min_bend_deg = 10, max_bend_deg = 90;
  // The motion must agree with the object's pose within hinge_fraction x diameter at a vertex
  // within hinge_reach_fraction x diameter of both motions' matches.
  double hinge_fraction = 0.03, hinge_reach_fraction = 0.08;
  // The field is kept only when it explains this many more matches (and this ratio) than the
  // object's rigid pose: otherwise the object is taken as rigid.
  int min_extra_inliers = 20;
  double min_inlier_ratio = 1.15;
  uint64_t seed = 0;
};

struct DeformationFit {
  DeformationField field;  // empty when the object is taken as rigid
  int inliers = 0;         // matches within the threshold under the field (before the decision)
  int rigid_inliers = 0;   // the same under the rigid pose
};

// model[i] (object frame) was matched to observed[i] (camera frame); T_cam_obj is the object's
// rigid pose; `vertices` the mesh the nodes are spread over; `threshold_m` the inlier distance.
DeformationFit fitDeformation(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& observed, const Pose& T_cam_obj,
                              const Vertices& vertices, double diameter_m, double threshold_m, const DeformationOptions& options = {});

// The field as infer's JSON holds it: {"nodes": [[x, y, z], ...], "T_cam_node": [4x4, ...],
// "sigma_m"}; null for a rigid object. The reader throws InputError naming the file and field.
nlohmann::json deformationToJson(const DeformationField& field);
DeformationField deformationFromJson(const nlohmann::json& j, const std::filesystem::path& file, const std::string& field);

}  // namespace canomap
