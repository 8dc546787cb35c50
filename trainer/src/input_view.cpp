#include "canomap/trainer/input_view.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <array>
#include <cmath>

#include "canomap/core/error.hpp"

namespace canomap {

double exposureGain(const cv::Mat& bgr, double target, double max_gain) {
  if (target <= 0 || bgr.empty()) return 1;
  if (bgr.type() != CV_8UC3) throw Error("auto-exposure expects an 8-bit BGR image");
  std::array<double, 256> linear{};
  for (int i = 0; i < 256; ++i) linear[size_t(i)] = std::pow(i / 255.0, 2.2);
  double sum = 0;
  for (int v = 0; v < bgr.rows; ++v) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < bgr.cols; ++u) sum += 0.114 * linear[row[u][0]] + 0.587 * linear[row[u][1]] + 0.299 * linear[row[u][2]];
  }
  const double mean = sum / double(bgr.total());
  return std::clamp(target / std::max(mean, 1e-6), 1.0, std::max(1.0, max_gain));
}

cv::Mat applyExposureGain(const cv::Mat& bgr, double gain) {
  if (gain <= 1) return bgr;
  cv::Mat lut(1, 256, CV_8U), out;
  const double factor = std::pow(gain, 1 / 2.2);
  for (int i = 0; i < 256; ++i) lut.at<uint8_t>(i) = cv::saturate_cast<uint8_t>(i * factor);
  cv::LUT(bgr, lut, out);
  return out;
}

void writeNetworkInput(const cv::Mat& rgb, float* planes) {
  const int W = rgb.cols, H = rgb.rows;
  auto write = [&](int x, int y, int c, float value01) { planes[(size_t(c) * H + y) * W + x] = (value01 - kImageMean[c]) / kImageStd[c]; };
  if (rgb.type() == CV_8UC3) {
    for (int y = 0; y < H; ++y) {
      const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(y);
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c) write(x, y, c, row[x][c] / 255.f);
    }
  } else if (rgb.type() == CV_32FC3) {
    for (int y = 0; y < H; ++y) {
      const cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c) write(x, y, c, std::clamp(row[x][c], 0.f, 1.f));
    }
  } else {
    throw Error("writeNetworkInput: expected an 8-bit or float RGB image");
  }
}

}  // namespace canomap
