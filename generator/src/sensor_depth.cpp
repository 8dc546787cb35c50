#include "sensor_depth.hpp"

#include <cmath>
#include <random>

namespace canomap::generator {

Plane<float> sensorDepth(const Plane<float>& exact, const RgbImage& rgb, const CameraIntrinsics& camera, uint64_t seed,
                         const SensorDepthModel& m) {
  const int W = exact.width, H = exact.height;
  Plane<float> out(W, H, 0.f);
  std::mt19937_64 rng(seed ^ 0xD1B54A32D192ED03ull);
  auto uniform = [&] { return double(rng() >> 11) * 0x1.0p-53; };
  auto gaussian = [&] { return std::sqrt(-2 * std::log(1 - uniform())) * std::cos(2 * M_PI * uniform()); };
  auto point = [&](int x, int y) { return Eigen::Vector3d(camera.rayDirection(x, y) * exact.at(x, y)); };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      // Draw the same number of random numbers for every pixel so that one pixel's fate does not
      // shift the noise of all the pixels after it.
      const double u_edge = uniform(), u_dark = uniform(), noise = gaussian();
      const double z = exact.at(x, y);
      if (z <= 0 || z < m.min_range_m || z > m.max_range_m) continue;
      bool edge = false;
      const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
      for (int k = 0; k < 4; ++k) {
        if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
        const double zn = exact.at(nx[k], ny[k]);
        if (zn <= 0 || std::abs(zn - z) > m.edge_jump_m + 0.01 * z) edge = true;
      }
      if (edge && u_edge < m.edge_dropout) continue;
      if (x > 0 && y > 0 && x + 1 < W && y + 1 < H && !edge) {
        const Eigen::Vector3d n = (point(x + 1, y) - point(x - 1, y)).cross(point(x, y + 1) - point(x, y - 1));
        const Eigen::Vector3d ray = camera.rayDirection(x, y).normalized();
        if (n.norm() > 0 && std::abs(n.normalized().dot(ray)) < m.grazing_cos) continue;
      }
      if (rgb.width == W && rgb.height == H) {
        const uint8_t* c = rgb.at(x, y);
        const double lum = 0.2126 * srgbToLinear(c[0] / 255.0) + 0.7152 * srgbToLinear(c[1] / 255.0) + 0.0722 * srgbToLinear(c[2] / 255.0);
        if (lum < m.dark_luminance && u_dark < m.dark_dropout) continue;
      }
      out.at(x, y) = float(z + (m.sigma_base_m + m.sigma_per_m2 * z * z) * noise);
    }
  return out;
}

}  // namespace canomap::generator
