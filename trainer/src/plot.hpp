// The validation's canonical-map PNG (curves: canomap/core/plot.hpp).
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "canomap/core/plot.hpp"

namespace canomap::trainer {

// One row per validation image: the input, the predicted canonical map (each foreground cell of
// the stride-4 output coloured by its predicted vertex) and the ground truth at the annotated
// points (same colours), so that a wrong part shows as a wrong colour. Vertex colours are the
// canonical positions scaled to the object's box (x, y, z -> R, G, B).
struct CanonicalMapRow {
  std::vector<float> image;          // [3, H, W] RGB in [0, 1]
  int width = 0, height = 0;
  std::vector<float> predicted_rgb;  // [h4 * w4 * 3], negative where background
  int map_width = 0, map_height = 0;
  std::vector<std::pair<float, float>> points;  // ground-truth points (input pixels)
  std::vector<std::array<float, 3>> point_rgb;
};
void plotCanonicalMaps(const std::filesystem::path& png, const std::vector<CanonicalMapRow>& rows);

}  // namespace canomap::trainer
