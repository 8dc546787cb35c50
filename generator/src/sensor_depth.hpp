// A Kinect-Azure-like depth sensor applied to an exact depth image: noise growing with distance,
// no return outside the working range, dropouts at depth edges, on grazing and on dark surfaces.
#pragma once

#include <cstdint>

#include "canomap/core/camera.hpp"
#include "canomap/core/image.hpp"

namespace canomap::generator {

struct SensorDepthModel {
  double min_range_m = 0.25, max_range_m = 3.86;  // NFOV unbinned working range
  double sigma_base_m = 0.0006, sigma_per_m2 = 0.0009;  // sigma(z) = base + per_m2 * z^2 (1.5 mm at 1 m)
  double edge_jump_m = 0.02;     // a neighbour this much nearer or farther (plus 1% of z) is an edge
  double edge_dropout = 0.8;     // probability of no return at an edge pixel
  double grazing_cos = 0.15;     // |cos| between the surface normal and the ray below this: no return
  double dark_luminance = 0.03;  // linear luminance of the RGB below this ...
  double dark_dropout = 0.5;     // ... drops the pixel with this probability
};

// Exact z-depth in metres (0 = none) -> sensor-like depth in metres (0 = no return). Seeded.
Plane<float> sensorDepth(const Plane<float>& exact, const RgbImage& rgb, const CameraIntrinsics& camera, uint64_t seed,
                         const SensorDepthModel& model = {});

}  // namespace canomap::generator
