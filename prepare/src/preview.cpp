// preview.png: the canonical mesh from three sides of its canonical frame, coloured by a scalar
// per vertex (prepare uses the geodesic distance from the vertex furthest along +x), so that a
// user sees the frame, the scale and whether the distances look right without opening a viewer.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "canomap/core/image.hpp"
#include "steps.hpp"

namespace canomap::detail {

namespace {

// A perceptually ordered blue -> cyan -> green -> yellow -> red ramp.
std::array<double, 3> colormap(double t) {
  static const double stops[5][3] = {{0.19, 0.07, 0.59}, {0.10, 0.62, 0.90}, {0.30, 0.80, 0.30}, {0.98, 0.80, 0.15}, {0.80, 0.10, 0.10}};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  return {stops[i][0] * (1 - f) + stops[i + 1][0] * f, stops[i][1] * (1 - f) + stops[i + 1][1] * f,
          stops[i][2] * (1 - f) + stops[i + 1][2] * f};
}

}  // namespace

void writePreview(const std::filesystem::path& path, const Vertices& v, const Faces& f, const Eigen::VectorXd& scalar) {
  constexpr int tile = 320;
  RgbImage image(3 * tile, tile, 255);
  // (u, v, depth towards the viewer) axes of each view, right-handed: from +z, from -y, from +x.
  const int axes[3][3] = {{0, 1, 2}, {0, 2, 1}, {1, 2, 0}};
  const double depth_sign[3] = {1, -1, 1};
  const Eigen::RowVector3d lo = v.colwise().minCoeff(), hi = v.colwise().maxCoeff(), mid = 0.5 * (lo + hi);
  const double scale = 0.9 * tile / std::max((hi - lo).maxCoeff(), 1e-12);
  const double smin = scalar.minCoeff(), smax = scalar.maxCoeff(), srange = std::max(smax - smin, 1e-30);
  for (int view = 0; view < 3; ++view) {
    const int au = axes[view][0], av = axes[view][1], ad = axes[view][2];
    std::vector<double> zbuf(size_t(tile) * tile, -std::numeric_limits<double>::infinity());
    for (Eigen::Index t = 0; t < f.rows(); ++t) {
      double px[3], py[3], pz[3], ps[3];
      for (int c = 0; c < 3; ++c) {
        const auto p = v.row(f(t, c));
        px[c] = tile / 2.0 + scale * (p[au] - mid[au]);
        py[c] = tile / 2.0 - scale * (p[av] - mid[av]);
        pz[c] = depth_sign[view] * p[ad];
        ps[c] = (scalar[f(t, c)] - smin) / srange;
      }
      const Eigen::Vector3d a = v.row(f(t, 0)), b = v.row(f(t, 1)), c3 = v.row(f(t, 2));
      const Eigen::Vector3d n = (b - a).cross(c3 - a).normalized();
      const double shade = 0.35 + 0.65 * std::abs(n[ad]);
      const double area = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]);
      if (std::abs(area) < 1e-12) continue;
      const int x0 = std::max(0, int(std::floor(std::min({px[0], px[1], px[2]})))), x1 = std::min(tile - 1, int(std::ceil(std::max({px[0], px[1], px[2]}))));
      const int y0 = std::max(0, int(std::floor(std::min({py[0], py[1], py[2]})))), y1 = std::min(tile - 1, int(std::ceil(std::max({py[0], py[1], py[2]}))));
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double qx = x + 0.5, qy = y + 0.5;
          const double w0 = ((px[1] - qx) * (py[2] - qy) - (px[2] - qx) * (py[1] - qy)) / area;
          const double w1 = ((px[2] - qx) * (py[0] - qy) - (px[0] - qx) * (py[2] - qy)) / area;
          const double w2 = 1 - w0 - w1;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          const double z = w0 * pz[0] + w1 * pz[1] + w2 * pz[2];
          double& zb = zbuf[size_t(y) * tile + x];
          if (z <= zb) continue;
          zb = z;
          const auto rgb = colormap(w0 * ps[0] + w1 * ps[1] + w2 * ps[2]);
          uint8_t* out = image.at(view * tile + x, y);
          for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>(std::lround(255 * std::clamp(rgb[k] * shade, 0.0, 1.0)));
        }
    }
  }
  writePng(path, image);
}

}  // namespace canomap::detail
