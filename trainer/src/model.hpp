// The CSE network (libtorch): a backbone with a top-down feature pyramid to stride 4, and heads
// for semantic segmentation (background + one class per object), a D-dimensional pixel embedding,
// CenterNet-style instance centres (one heatmap per object) and box sizes. Vertex embeddings are
// normalize(Phi A) with the bundle's fixed LBO basis Phi and a trained K x D matrix A per object.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace canomap::trainer {

struct ModelConfig {
  std::string arch = "small";  // small | resnet50-fpn
  int objects = 1;
  int embedding_dim = 16;
  std::vector<int> lbo_dims;   // K per object
  // A crop's own instance (Mask R-CNN's per-RoI mask): one more logit channel, "this cell belongs
  // to the instance the crop is centred on", from a head of its own that also sees the cells'
  // coordinates. The segmentation head classes pixels by object only, so two touching instances
  // of one object are one mask there.
  bool instance_mask = false;
  int outputChannels() const { return (objects + 1) + embedding_dim + objects + 2 + (instance_mask ? 1 : 0); }
};

// The network a training run's config.json (also a model file's `canomap_config`) describes:
// the one place that reads it, for training, export and the model readers.
ModelConfig modelConfigFromJson(const nlohmann::json& run_config);

struct NetOutput {
  torch::Tensor segmentation;  // [B, C + 1, h, w] logits
  torch::Tensor embedding;     // [B, D, h, w] raw (normalize after sampling)
  torch::Tensor centre;        // [B, C, h, w] logits
  torch::Tensor size;          // [B, 2, h, w] box (w, h) / input size
  torch::Tensor instance;      // [B, 1, h, w] logits of the centred instance (undefined without instance_mask)
};

class CseNetImpl : public torch::nn::Module {
 public:
  explicit CseNetImpl(const ModelConfig& config);
  // All heads in one tensor [B, outputChannels(), H/4, W/4] (the exported/ONNX graph).
  torch::Tensor forward(torch::Tensor image);
  NetOutput split(const torch::Tensor& packed) const;
  // Unit vertex embeddings of object o from its basis Phi [N, K]; of the vertices `rows` only
  // (ascending ids) when not empty.
  torch::Tensor vertexEmbeddings(int object, const torch::Tensor& phi, const std::vector<int64_t>& rows = {}) const;
  const ModelConfig& config() const { return config_; }
  torch::nn::Module& backbone() { return *backbone_; }
  torch::nn::Sequential& head() { return head_; }
  torch::nn::Sequential& instanceHead() { return instance_head_; }

 private:
  ModelConfig config_;
  std::shared_ptr<torch::nn::Module> backbone_;
  torch::nn::Sequential head_{nullptr};
  torch::nn::Sequential instance_head_{nullptr};  // on the features and 2 coordinate channels
  std::vector<torch::Tensor> vertex_maps_;  // A per object, [K, D]
};
TORCH_MODULE(CseNet);

// The network's convolutions and matrix products in bfloat16 on the CPU for the guard's scope
// (libtorch's autocast; parameters, gradients and the optimizer stay float32). Autocast is
// per thread: each replica's thread sets its own. `on` false: a no-op.
class CpuBf16Autocast {
 public:
  explicit CpuBf16Autocast(bool on);
  ~CpuBf16Autocast();
  CpuBf16Autocast(const CpuBf16Autocast&) = delete;
  CpuBf16Autocast& operator=(const CpuBf16Autocast&) = delete;

 private:
  bool on_, was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kBFloat16;
};
// Whether this CPU computes bfloat16 natively (AVX512-BF16 or AMX): without it oneDNN emulates
// bfloat16, slower than float32.
bool cpuHasNativeBf16();

// Losses (cse-facts.md): the soft embedding loss against geodesic targets,
//   q = softmax(-G[gt, :] / sigma_g), p = log_softmax(-|e - E|^2 / sigma_e), loss = mean(-sum q p),
// with e [P, D] and E [N, D] unit vectors and G rows [P, N] (metres).
torch::Tensor softEmbeddingLoss(const torch::Tensor& e, const torch::Tensor& E, const torch::Tensor& geodesic_rows, double sigma_e,
                                double sigma_g);
// CenterNet's penalty-reduced focal loss on centre heatmaps (alpha 2, beta 4), normalized by the peaks.
torch::Tensor centreFocalLoss(const torch::Tensor& logits, const torch::Tensor& target);
// The instance head's coordinate channels for maps of h x w cells: x and y of each cell centre,
// -1 at the left/top edge to 1 at the right/bottom, [1, 2, h, w].
torch::Tensor cellCoordinates(int64_t h, int64_t w, const torch::TensorOptions& options = {});
// Bilinear samples of a [B, D, h, w] map at input-pixel points (x, y) [P, 2] of images batch_index [P]
// (grouped by image in batch order): [P, D].
torch::Tensor samplePoints(const torch::Tensor& map, const torch::Tensor& batch_index, const torch::Tensor& xy, int input_width, int input_height);

}  // namespace canomap::trainer

namespace canomap::trainer {
// Writes the network (`small` configuration, in eval mode, batch 1, input W x H) as an ONNX graph:
// batch norms folded into the convolutions, nearest Resize to the pyramid's exact sizes. One
// output "maps" [1, outputChannels, H/4, W/4], the same tensor as CseNetImpl::forward.
void writeOnnx(CseNet& net, int width, int height, const std::string& path);
}  // namespace canomap::trainer
