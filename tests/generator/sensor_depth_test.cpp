// The Kinect-like depth model on synthetic depth images with known answers.
#include <gtest/gtest.h>

#include <cmath>

#include "sensor_depth.hpp"

namespace canomap::generator {
namespace {

CameraIntrinsics camera() {
  CameraIntrinsics k;
  k.width = 200, k.height = 150, k.fx = k.fy = 180, k.cx = 99.5, k.cy = 74.5;
  return k;
}

TEST(SensorDepth, NoiseGrowsWithDistanceAsModelled) {
  const CameraIntrinsics k = camera();
  RgbImage grey(k.width, k.height, 128);
  for (double z : {0.5, 1.0, 2.0}) {
    Plane<float> flat(k.width, k.height, float(z));  // a wall facing the camera
    const Plane<float> noisy = sensorDepth(flat, grey, k, 42);
    double sum = 0, sum2 = 0;
    int64_t n = 0;
    for (int y = 2; y < k.height - 2; ++y)
      for (int x = 2; x < k.width - 2; ++x) {
        const double d = noisy.at(x, y);
        ASSERT_GT(d, 0) << "a frontal wall in range has no dropouts";
        sum += d - z, sum2 += (d - z) * (d - z), ++n;
      }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    const double expected = 0.0006 + 0.0009 * z * z;
    EXPECT_NEAR(sd, expected, 0.05 * expected) << "z = " << z;
    EXPECT_NEAR(mean, 0.0, 4 * expected / std::sqrt(double(n)));
  }
}

TEST(SensorDepth, DropsEdgesGrazingDarkAndOutOfRangeAndIsSeeded) {
  const CameraIntrinsics k = camera();
  Plane<float> z(k.width, k.height, 1.0f);
  for (int y = 0; y < k.height; ++y)
    for (int x = 150; x < k.width; ++x) z.at(x, y) = 5.0f;  // beyond the working range
  for (int y = 0; y < k.height; ++y)
    for (int x = 50; x < 100; ++x) z.at(x, y) = 0.6f;  // a box in front: depth edges at x = 49/50 and 99/100
  RgbImage rgb(k.width, k.height, 128);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) rgb.at(x, y)[0] = rgb.at(x, y)[1] = rgb.at(x, y)[2] = 5;  // a dark patch
  const Plane<float> a = sensorDepth(z, rgb, k, 7), b = sensorDepth(z, rgb, k, 7), c = sensorDepth(z, rgb, k, 8);
  EXPECT_EQ(a.pixels, b.pixels) << "same seed, same image";
  EXPECT_NE(a.pixels, c.pixels);
  int far = 0, edge = 0, dark = 0;
  for (int y = 0; y < k.height; ++y) far += a.at(170, y) == 0, edge += a.at(50, y) == 0 || a.at(49, y) == 0;
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 40; ++x) dark += a.at(x, y) == 0;
  EXPECT_EQ(far, k.height);
  EXPECT_GT(edge, k.height / 2);
  EXPECT_NEAR(dark / 800.0, 0.5, 0.08);
  // Grazing: a floor seen almost edge-on has no return.
  Plane<float> floor(k.width, k.height, 0.f);
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) floor.at(x, y) = 0.4f + 0.022f * x;  // 2.2 cm per pixel at 0.5 m: below the edge jump, ~83 deg incidence
  const Plane<float> g = sensorDepth(floor, rgb, k, 1);
  int grazing = 0;
  for (int y = 60; y < 80; ++y)
    for (int x = 3; x < 8; ++x) grazing += g.at(x, y) == 0;
  EXPECT_EQ(grazing, 100);
}

}  // namespace
}  // namespace canomap::generator
