// The ONNX export run by OpenCV's DNN module (not written by us) against libtorch on the same input.
#include <gtest/gtest.h>

#include <opencv2/dnn.hpp>

#include "model.hpp"
#include "test_meshes.hpp"

namespace canomap::trainer {
namespace {

// Writes `arch` at W x H, runs it with OpenCV's DNN and returns the largest difference to libtorch.
double onnxVsLibtorch(const std::string& arch, int W, int H, bool instance_mask = false) {
  torch::manual_seed(3);
  ModelConfig config;
  config.arch = arch;
  config.objects = 2;
  config.embedding_dim = 16;
  config.lbo_dims = {32, 32};
  config.instance_mask = instance_mask;
  CseNet net(config);
  // Non-trivial batch-norm statistics: a few training-mode passes over random images.
  net->train();
  for (int i = 0; i < 3; ++i) net->forward(torch::randn({2, 3, H, W}) * 1.5 + 0.2);
  net->eval();
  const auto file = test::scratchDir("onnx") / (arch + (instance_mask ? "-instance" : "") + ".onnx");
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
  EXPECT_EQ(out.dims, 4);
  EXPECT_EQ(out.size[1], config.outputChannels());
  EXPECT_EQ(out.size[2], expected.size(2));
  EXPECT_EQ(out.size[3], expected.size(3));
  if (out.dims != 4 || out.size[2] != expected.size(2) || out.size[3] != expected.size(3)) return 1e9;
  const float* got = out.ptr<float>();
  const float* want = expected.data_ptr<float>();
  double worst = 0, scale = 0;
  for (int64_t i = 0; i < expected.numel(); ++i) worst = std::max(worst, double(std::abs(got[i] - want[i]))), scale = std::max(scale, double(std::abs(want[i])));
  std::printf("%s: OpenCV DNN vs libtorch: max |difference| %.2e over %lld outputs (max |output| %.2f)\n", arch.c_str(), worst, (long long)expected.numel(), scale);
  return worst;
}

// 160 x 120 exercises the uneven pyramid (120 -> 60 -> 30 -> 15 -> 8 and back up).
TEST(Onnx, OpenCvDnnMatchesLibtorchSmall) { EXPECT_LT(onnxVsLibtorch("small", 160, 120), 1e-4); }

// The ResNet-50 bottlenecks, max pool and FPN; 96 x 72 keeps the test quick and uneven (72 -> 18 -> 9 -> 5 -> 3).
TEST(Onnx, OpenCvDnnMatchesLibtorchResNet50Fpn) { EXPECT_LT(onnxVsLibtorch("resnet50-fpn", 96, 72), 1e-4); }

// The instance mask head: its coordinate channels (a constant of the graph) and its own trunk.
TEST(Onnx, OpenCvDnnMatchesLibtorchWithTheInstanceMaskHead) {
  EXPECT_LT(onnxVsLibtorch("small", 160, 120, true), 1e-4);
  EXPECT_LT(onnxVsLibtorch("resnet50-fpn", 96, 72, true), 1e-4);
}

}  // namespace
}  // namespace canomap::trainer
