#include "canomap/trainer/input_view.hpp"

#include <opencv2/core.hpp>

#include <algorithm>

#include "canomap/core/error.hpp"

namespace canomap {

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
