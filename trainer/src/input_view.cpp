#include "canomap/trainer/input_view.hpp"

#include <opencv2/core.hpp>

#include <algorithm>

#include "canomap/core/error.hpp"

namespace canomap {

void writeNetworkInput(const cv::Mat& rgb, float* planes) {
  const bool bytes = rgb.type() == CV_8UC3;
  if (!bytes && rgb.type() != CV_32FC3) throw Error("writeNetworkInput: expected an 8-bit or float RGB image");
  const int W = rgb.cols, H = rgb.rows;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) {
        const float value = bytes ? rgb.ptr<cv::Vec3b>(y)[x][c] / 255.f : std::clamp(rgb.ptr<cv::Vec3f>(y)[x][c], 0.f, 1.f);
        planes[(size_t(c) * H + y) * W + x] = (value - kImageMean[c]) / kImageStd[c];
      }
}

}  // namespace canomap
