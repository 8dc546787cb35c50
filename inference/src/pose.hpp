// Poses from 3D-3D correspondences (model point in the object frame -> observed point in the
// camera frame): least squares (Algorithm 1, step 4), RANSAC over minimal 3-point samples,
// point-to-plane ICP against observed depth, and PnP for RGB-only input.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "canomap/core/camera.hpp"
#include "canomap/core/kdtree.hpp"
#include "canomap/core/mesh.hpp"

namespace canomap::inference {

using Points = Eigen::Matrix3Xd;  // one point per column

// The rigid transform T (no scale) minimising sum |T model_i - observed_i|^2 (Umeyama's method,
// Eigen::umeyama). Needs 3 non-collinear points; returns false otherwise.
bool fitRigid(const Points& model, const Points& observed, Pose& T);

struct RansacOptions {
  double inlier_threshold_m = 0.015;  // |T m - o| below it counts as an inlier
  int max_iterations = 1000;          // minimal samples at most (fewer once the confidence is reached)
  double confidence = 0.999;
  int refinements = 3;                // least-squares refits on the inliers, then re-scoring
  // Hypotheses are scored on a fixed random subset of this many correspondences (all when fewer);
  // the best one's inliers and refinements use every correspondence.
  int score_sample = 1000;
  uint64_t seed = 0;
};

struct RansacResult {
  bool ok = false;
  Pose T = Pose::Identity();
  std::vector<int> inliers;  // indices into the correspondences
  double rms_m = 0;          // over the inliers
  int iterations = 0;
};

// RANSAC over 3-point samples (samples whose pairwise distances disagree between model and
// observation by more than twice the threshold are rejected before a fit), scored by inlier
// count, then refined by least squares on the inliers.
RansacResult ransacRigid(const Points& model, const Points& observed, const RansacOptions& options);

// RANSAC on the matches and on their mirror images (each match's vertex replaced by its mirror
// vertex, for objects with a mirror plane; `mirrored_model` empty otherwise): a network that
// confuses left and right gives a consistent pose only for the mirrored set. Keeps the set with
// more inliers and says which in *mirrored.
RansacResult ransacRigidOrMirror(const Points& model, const Points& mirrored_model, const Points& observed, const RansacOptions& options,
                                 bool* mirrored);

struct IcpOptions {
  int iterations = 15;
  double max_distance_m = 0.02;  // pairs further apart are left out (trimmed)
};

// Point-to-plane ICP of the mesh (object frame, with vertex normals; `tree` over its vertices) at
// pose T towards the observed camera-frame points: each observed point is paired with its nearest
// mesh vertex. Returns the refined pose and, in *rms_m, the point-to-plane RMS of the final pairs.
Pose refineIcp(const Vertices& mesh_vertices, const Vertices& mesh_normals, const PointKdTree& tree, const Points& observed, const Pose& T,
               const IcpOptions& options, double* rms_m = nullptr, int* pairs = nullptr);

struct PnpResult {
  bool ok = false;
  Pose T = Pose::Identity();
  std::vector<int> inliers;
  double rms_px = 0;
};
// OpenCV's solvePnPRansac (then Levenberg-Marquardt on the inliers) on pixel -> model point pairs.
PnpResult ransacPnp(const Points& model, const std::vector<Eigen::Vector2d>& pixels, const CameraIntrinsics& camera, double reprojection_px,
                    int iterations, uint64_t seed);

}  // namespace canomap::inference
