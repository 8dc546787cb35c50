#include "plot.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"

namespace canomap::trainer {

void plotCanonicalMaps(const std::filesystem::path& png, const std::vector<CanonicalMapRow>& rows) {
  if (rows.empty()) return;
  const int W = rows[0].width, H = rows[0].height, gap = 4;
  cv::Mat out(int(rows.size()) * (H + gap), 3 * W + 2 * gap, CV_8UC3, cv::Scalar(255, 255, 255));
  auto to_bgr = [](const float* rgb) { return cv::Vec3b(uchar(std::clamp(rgb[2], 0.f, 1.f) * 255), uchar(std::clamp(rgb[1], 0.f, 1.f) * 255), uchar(std::clamp(rgb[0], 0.f, 1.f) * 255)); };
  for (size_t r = 0; r < rows.size(); ++r) {
    const CanonicalMapRow& row = rows[r];
    cv::Mat image(H, W, CV_8UC3);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const float rgb[3] = {row.image[(size_t(0) * H + y) * W + x], row.image[(size_t(1) * H + y) * W + x], row.image[(size_t(2) * H + y) * W + x]};
        image.at<cv::Vec3b>(y, x) = to_bgr(rgb);
      }
    cv::Mat dim = image * 0.4;
    cv::Mat predicted = dim.clone();
    const double sx = double(W) / row.map_width, sy = double(H) / row.map_height;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const int mx = std::min(row.map_width - 1, int(x / sx)), my = std::min(row.map_height - 1, int(y / sy));
        const float* rgb = &row.predicted_rgb[(size_t(my) * row.map_width + mx) * 3];
        if (rgb[0] >= 0) predicted.at<cv::Vec3b>(y, x) = to_bgr(rgb);
      }
    cv::Mat truth = dim.clone();
    for (size_t k = 0; k < row.points.size(); ++k) {
      const cv::Vec3b c = to_bgr(row.point_rgb[k].data());
      cv::circle(truth, cv::Point(int(std::lround(row.points[k].first)), int(std::lround(row.points[k].second))), 2, cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    }
    const int top = int(r) * (H + gap);
    image.copyTo(out(cv::Rect(0, top, W, H)));
    predicted.copyTo(out(cv::Rect(W + gap, top, W, H)));
    truth.copyTo(out(cv::Rect(2 * (W + gap), top, W, H)));
  }
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", out, bytes)) throw Error("cannot encode " + png.string());
  writeFileAtomic(png, std::string(bytes.begin(), bytes.end()));
}

}  // namespace canomap::trainer
