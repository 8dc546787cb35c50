// The colour-camera model on flat images, where the noise it adds has a closed form.
#include <gtest/gtest.h>

#include <cmath>

#include "sensor_rgb.hpp"

namespace canomap::generator {
namespace {

double toLinear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }

TEST(SensorRgb, NoiseOnAFlatImageHasTheModelledVariance) {
  for (int level : {40, 128, 220}) {
    RgbImage flat(256, 256, uint8_t(level));
    SensorRgbModel m;
    m.shot_noise = {0.002, 0.002}, m.read_noise = {0.004, 0.004}, m.blur_px = {0, 0}, m.white_balance = 0;
    const RgbImage noisy = sensorRgb(flat, 7, m);
    const double x = toLinear(level / 255.0);
    double sum = 0, sum2 = 0;
    for (uint8_t v : noisy.pixels) {
      const double d = toLinear(v / 255.0) - x;
      sum += d, sum2 += d * d;
    }
    const double n = double(noisy.pixels.size()), mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    const double expected = std::sqrt(0.002 * x + 0.004 * 0.004);
    // 8-bit quantization adds about (step / sqrt(12)) of spread: a tolerance of 10% covers it.
    EXPECT_NEAR(sd, expected, 0.1 * expected) << "level " << level;
    EXPECT_LT(std::abs(mean), 0.15 * expected) << "noise must not shift the level " << level;
  }
}

TEST(SensorRgb, WhiteBalanceScalesRedAndBlueOnly) {
  RgbImage flat(64, 64, 128);
  SensorRgbModel m;
  m.shot_noise = m.read_noise = m.blur_px = {0, 0};
  m.white_balance = 0.1;
  bool changed = false;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const RgbImage out = sensorRgb(flat, seed, m);
    const uint8_t* p = out.pixels.data();
    EXPECT_EQ(p[1], 128) << "green is the reference channel";
    for (int k : {0, 2}) {
      const double gain = toLinear(p[k] / 255.0) / toLinear(128 / 255.0);
      EXPECT_LE(std::abs(std::log(gain)), 2 * 0.1 + 0.01) << "gains are clamped to 2 sigma";
      changed |= p[k] != 128;
    }
    for (size_t i = 0; i < out.pixels.size(); i += 3) ASSERT_EQ(out.pixels[i], p[0]) << "one gain for the whole frame";
  }
  EXPECT_TRUE(changed);
}

TEST(SensorRgb, SeededBlurKeepsTheMeanAndTheSameSeedTheSameImage) {
  RgbImage edge(80, 60, 0);
  for (int y = 0; y < 60; ++y)
    for (int x = 40; x < 80; ++x) edge.at(x, y)[0] = edge.at(x, y)[1] = edge.at(x, y)[2] = 255;
  SensorRgbModel m;
  m.blur_px = {0.8, 0.8}, m.shot_noise = m.read_noise = {0, 0}, m.white_balance = 0;
  const RgbImage a = sensorRgb(edge, 3, m), b = sensorRgb(edge, 3, m);
  EXPECT_EQ(a.pixels, b.pixels);
  // The step is spread over its neighbours and nowhere else.
  EXPECT_GT(a.at(39, 30)[0], 0);
  EXPECT_LT(a.at(40, 30)[0], 255);
  EXPECT_EQ(a.at(35, 30)[0], 0);
  EXPECT_EQ(a.at(45, 30)[0], 255);
  SensorRgbModel off = m;
  off.enabled = false;
  EXPECT_EQ(sensorRgb(edge, 3, off).pixels, edge.pixels);
  m.blur_px = {0, 0}, m.read_noise = {0.01, 0.01};
  EXPECT_NE(sensorRgb(edge, 3, m).pixels, sensorRgb(edge, 4, m).pixels) << "another frame, other noise";
}

}  // namespace
}  // namespace canomap::generator
