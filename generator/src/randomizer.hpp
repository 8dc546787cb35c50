// Draws FrameSpecs from (dataset seed, frame index): the C++ half of `canomap generate`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "canomap/core/frame_spec.hpp"
#include "canomap/core/mesh.hpp"
#include "canomap/generator/scene_config.hpp"
#include "placement.hpp"

namespace canomap::generator {

// A rigid model the randomizer can place: a target (metric, from its bundle) or clutter (unit diameter).
struct PlaceableModel {
  std::string name;
  int obj_id = 0;  // targets only
  Vertices vertices;
  Faces faces;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  std::vector<RestingPose> rests;
  double diameter = 1.0;

  static PlaceableModel make(std::string name, int obj_id, Vertices v, Faces f);
};

uint64_t frameSeed(uint64_t dataset_seed, int64_t frame);

class Randomizer {
 public:
  Randomizer(SceneConfig scene, const std::vector<PlaceableModel>* targets, const std::vector<PlaceableModel>* clutter, uint64_t dataset_seed);
  // The spec of global frame `frame`, re-drawn (deterministically) until every target shows at
  // least scene.min_visible_fraction of its silhouette; `attempts` reports how many draws it took.
  FrameSpec draw(int64_t frame, int* attempts = nullptr) const;

  // Visible fraction of each target in `spec` (ray cast at a quarter of the resolution).
  std::vector<double> visibleFractions(const FrameSpec& spec) const;

 private:
  FrameSpec drawOnce(int64_t frame, uint64_t seed) const;
  SceneConfig scene_;
  const std::vector<PlaceableModel>* targets_;
  const std::vector<PlaceableModel>* clutter_;
  uint64_t dataset_seed_;
};

// Deformed (or rest) vertices of a target instance in its object frame.
Vertices instanceVertices(const PlaceableModel& model, const InstanceSpec& instance);

}  // namespace canomap::generator
