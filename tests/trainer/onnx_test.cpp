// The ONNX export run by OpenCV's DNN module (not written by us) against libtorch on the same input.
#include <gtest/gtest.h>

#include <opencv2/dnn.hpp>

#include "model.hpp"
#include "test_meshes.hpp"

namespace canomap::trainer {
namespace {

TEST(Onnx, OpenCvDnnMatchesLibtorch) {
  torch::manual_seed(3);
  ModelConfig config;
  config.objects = 2;
  config.embedding_dim = 16;
  config.lbo_dims = {32, 32};
  CseNet net(config);
  // Non-trivial batch-norm statistics: a few training-mode passes over random images.
  net->train();
  for (int i = 0; i < 3; ++i) net->forward(torch::randn({2, 3, 120, 160}) * 1.5 + 0.2);
  net->eval();
  // 160 x 120 exercises the uneven pyramid (120 -> 60 -> 30 -> 15 -> 8 and back up).
  const int W = 160, H = 120;
  const auto file = test::scratchDir("onnx") / "model.onnx";
  writeOnnx(net, W, H, file.string());

  const auto input = torch::randn({1, 3, H, W});
  torch::Tensor expected;
  {
    torch::NoGradGuard no_grad;
    expected = net->forward(input).contiguous();
  }
  cv::dnn::Net dnn = cv::dnn::readNetFromONNX(file.string());
  const int dims[4] = {1, 3, H, W};
  cv::Mat blob(4, dims, CV_32F, input.data_ptr<float>());
  dnn.setInput(blob);
  const cv::Mat out = dnn.forward();
  ASSERT_EQ(out.dims, 4);
  ASSERT_EQ(out.size[1], config.outputChannels());
  ASSERT_EQ(out.size[2], expected.size(2));
  ASSERT_EQ(out.size[3], expected.size(3));
  const float* got = out.ptr<float>();
  const float* want = expected.data_ptr<float>();
  double worst = 0, scale = 0;
  for (int64_t i = 0; i < expected.numel(); ++i) worst = std::max(worst, double(std::abs(got[i] - want[i]))), scale = std::max(scale, double(std::abs(want[i])));
  std::printf("OpenCV DNN vs libtorch: max |difference| %.2e over %lld outputs (max |output| %.2f)\n", worst, (long long)expected.numel(), scale);
  EXPECT_LT(worst, 1e-4);
}

}  // namespace
}  // namespace canomap::trainer
