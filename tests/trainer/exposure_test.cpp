// Auto-exposure (input_view.hpp; training and inference apply it): a dark frame is brought up to
// the target mean luminance in linear light, a bright one is left alone. And training's darker
// captures of a frame (dataset.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <random>

#include "canomap/core/error.hpp"
#include "canomap/core/image.hpp"
#include "canomap/core/sensor_noise.hpp"
#include "canomap/trainer/input_view.hpp"
#include "dataset.hpp"

using namespace canomap;

namespace {

double meanLuminance(const cv::Mat& bgr) {  // linear light, sRGB as linear^(1/2.2)
  double sum = 0;
  for (int v = 0; v < bgr.rows; ++v)
    for (int u = 0; u < bgr.cols; ++u) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(v, u);
      sum += 0.114 * std::pow(p[0] / 255.0, 2.2) + 0.587 * std::pow(p[1] / 255.0, 2.2) + 0.299 * std::pow(p[2] / 255.0, 2.2);
    }
  return sum / double(bgr.total());
}

}  // namespace

TEST(Exposure, AUniformGreyIsBroughtToTheTarget) {
  const cv::Mat grey(20, 30, CV_8UC3, cv::Scalar(64, 64, 64));
  const double mean = std::pow(64 / 255.0, 2.2);
  const double gain = exposureGain(grey, 0.15, 16);
  EXPECT_NEAR(gain, 0.15 / mean, 1e-9);
  const cv::Mat out = applyExposureGain(grey, gain);
  const int expected = int(std::lround(64 * std::pow(gain, 1 / 2.2)));
  EXPECT_EQ(out.at<cv::Vec3b>(7, 11), cv::Vec3b(uint8_t(expected), uint8_t(expected), uint8_t(expected)));
  EXPECT_NEAR(meanLuminance(out), 0.15, 0.15 * 0.02);
}

TEST(Exposure, ATextureDarkenedAsTheTrainerDoesIsRestored) {
  // A random colour texture, then a camera exposure of x0.1 in linear light (the trainer's
  // augmentation: sRGB times exposure^(1/2.2)).
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> value(40, 230);
  cv::Mat texture(48, 64, CV_8UC3);
  for (int v = 0; v < texture.rows; ++v)
    for (int u = 0; u < texture.cols; ++u) texture.at<cv::Vec3b>(v, u) = cv::Vec3b(uint8_t(value(rng)), uint8_t(value(rng)), uint8_t(value(rng)));
  cv::Mat dark;
  texture.convertTo(dark, CV_8UC3, std::pow(0.1, 1 / 2.2));
  const double target = meanLuminance(texture);
  const double gain = exposureGain(dark, target, 16);
  EXPECT_NEAR(gain, 10, 0.6);  // 8-bit rounding of the dark frame
  const cv::Mat restored = applyExposureGain(dark, gain);
  EXPECT_NEAR(meanLuminance(restored), target, 0.02 * target);
  double diff = 0;
  for (int v = 0; v < texture.rows; ++v)
    for (int u = 0; u < texture.cols; ++u)
      for (int c = 0; c < 3; ++c) diff += std::abs(restored.at<cv::Vec3b>(v, u)[c] - texture.at<cv::Vec3b>(v, u)[c]);
  EXPECT_LT(diff / double(texture.total() * 3), 2.0);  // within two levels of the original on average
}

TEST(Exposure, BrightFramesAreLeftAloneAndTheGainIsBounded) {
  const cv::Mat bright(10, 10, CV_8UC3, cv::Scalar(200, 180, 220));
  EXPECT_EQ(exposureGain(bright, 0.15, 16), 1.0);
  const cv::Mat same = applyExposureGain(bright, 1.0);
  EXPECT_EQ(cv::countNonZero(same.reshape(1) != bright.reshape(1)), 0);
  const cv::Mat black(10, 10, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_EQ(exposureGain(black, 0.15, 16), 16.0);
  EXPECT_EQ(exposureGain(black, 0.0, 16), 1.0);  // off
  const cv::Mat white = applyExposureGain(cv::Mat(4, 4, CV_8UC3, cv::Scalar(250, 250, 250)), 16);
  EXPECT_EQ(white.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));  // saturates
  EXPECT_THROW(exposureGain(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0.1, 0.1, 0.1)), 0.15, 16), Error);
}

TEST(Exposure, ADarkerCaptureHasTheScaledSignalAndTheCamerasNoiseAtThatLevel) {
  const cv::Mat grey(200, 200, CV_8UC3, cv::Scalar(128, 128, 128));
  const double signal = srgbToLinear(128 / 255.0) / 16;
  const cv::Mat dark = canomap::trainer::darkerCapture(grey, 1.0 / 16, 11);
  double sum = 0, sum2 = 0;
  for (int v = 0; v < dark.rows; ++v)
    for (int u = 0; u < dark.cols; ++u) {
      const double l = srgbToLinear(dark.at<cv::Vec3b>(v, u)[1] / 255.0);
      sum += l, sum2 += l * l;
    }
  const double n = double(dark.total()), mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, signal, 0.03 * signal);
  // The noise lies between the quietest and the noisiest camera of the ranges.
  EXPECT_GT(sigma, 0.9 * sensorNoiseSigma(signal, kSensorShotNoise.first, kSensorReadNoise.first));
  EXPECT_LT(sigma, 1.1 * sensorNoiseSigma(signal, kSensorShotNoise.second, kSensorReadNoise.second));
  // Seeded: the same seed gives the same frame, another seed another one.
  EXPECT_EQ(cv::countNonZero(canomap::trainer::darkerCapture(grey, 1.0 / 16, 11).reshape(1) != dark.reshape(1)), 0);
  EXPECT_GT(cv::countNonZero(canomap::trainer::darkerCapture(grey, 1.0 / 16, 12).reshape(1) != dark.reshape(1)), 0);
  EXPECT_THROW(canomap::trainer::darkerCapture(cv::Mat(4, 4, CV_32FC3), 0.5, 1), Error);
}
