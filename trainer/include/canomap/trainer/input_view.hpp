// How an image becomes the network's input, shared by training samples and inference: the
// normalization, the padding colour, and the view of one instance (a crop around its box).
#pragma once

namespace cv {
class Mat;
}

namespace canomap {

// Network input = (RGB in [0, 1] - mean) / std, per channel (ImageNet's statistics).
constexpr float kImageMean[3] = {0.485f, 0.456f, 0.406f}, kImageStd[3] = {0.229f, 0.224f, 0.225f};
// The network's input planes [3, H, W] of an RGB view (channel order R, G, B): CV_8UC3 (0-255)
// or CV_32FC3 (0-1, clamped), H x W as the view.
void writeNetworkInput(const cv::Mat& rgb, float* planes);
// Where a view extends past the image it is filled with the mean colour (input 0), not a
// reflection: a reflected copy of an object would be a second object labelled background.
constexpr double kPadBgr[3] = {255.0 * 0.406, 255.0 * 0.456, 255.0 * 0.485};

// Auto-exposure, before training's augmentation and before inference's network: a frame whose
// mean luminance in linear light (sRGB taken as linear^(1/2.2)) is under `target` is brightened to
// it by a gain of at most max_gain (every sRGB value times gain^(1/2.2), saturating); a brighter
// frame is left as it is. 0.15 is the 5th percentile of the tabletop recipe's frames (median
// 0.38): a dim room's frames (0.005-0.1) are darker than any view the trainer's exposure
// augmentation makes of them.
constexpr double kExposureTarget = 0.15, kMaxExposureGain = 16;
// The gain, in [1, max_gain] (1 also for target 0: off), and the 8-bit BGR image under it.
double exposureGain(const cv::Mat& bgr, double target, double max_gain);
cv::Mat applyExposureGain(const cv::Mat& bgr, double gain);

// input pixel = scale * image pixel + (tx, ty), centres at integers.
struct ViewTransform {
  double scale = 1, tx = 0, ty = 0;
};

// The whole image scaled to fit the input and centred.
inline ViewTransform fitView(int image_width, int image_height, int input_width, int input_height) {
  const double sx = double(input_width) / image_width, sy = double(input_height) / image_height, s = sx < sy ? sx : sy;
  return {s, (input_width - image_width * s) / 2, (input_height - image_height * s) / 2};
}

// An instance whose box has centre (cx, cy) (pixel-centre coordinates) and size w x h (image
// pixels): the box centred in the input, its longer side (relative to the input's) at `extent`.
inline ViewTransform cropView(double cx, double cy, double w, double h, double extent, int input_width, int input_height) {
  const double rel = w / input_width > h / input_height ? w / input_width : h / input_height;
  const double s = extent / (rel > 1e-9 ? rel : 1e-9);
  return {s, (input_width - 1) / 2.0 - cx * s, (input_height - 1) / 2.0 - cy * s};
}

}  // namespace canomap
