// The one reader of a `.cmap` model file (what `canomap export` writes): the run's config, and
// per object the trained vertex embeddings, the canonical mesh and the symmetry map. The reader
// lives beside the network because the file is a libtorch archive of it; inference and every
// later stage open model files only through it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "canomap/core/mesh.hpp"

namespace canomap {

struct ModelObject {
  std::string name;
  double diameter_m = 0;
  int64_t vertex_count = 0;
  std::vector<float> embeddings;  // [N, D] unit rows
  Vertices vertices;              // canonical.ply's vertices, metres, object frame
  Faces faces;
  std::vector<int32_t> symmetry;  // [N] mirror involution, empty when the object has none
};

struct ModelFile {
  std::filesystem::path path;
  nlohmann::json config;  // the run's config.json
  std::string arch;       // small | resnet50-fpn
  int input_width = 0, input_height = 0;  // the network's input (training) size
  int embedding_dim = 0;
  // Trained on instance crops (config augment.crop_probability > 0): the middle of their extent
  // range, at which inference's second pass views each instance (input_view.hpp). 0: none.
  double crop_extent = 0;
  // The network has a mask head of a crop's own instance (config instance_mask, trainer/src/model.hpp).
  bool instance_mask = false;
  std::vector<ModelObject> objects;
  int objectCount() const { return int(objects.size()); }
  // Channels of the network's one output: (C + 1) segmentation logits, D embedding, C centre
  // logits, 2 box sizes, and with instance_mask 1 centred-instance logit, at stride 4 of the input.
  int outputChannels() const { return (objectCount() + 1) + embedding_dim + objectCount() + 2 + (instance_mask ? 1 : 0); }
};

// Reads and checks a model file: the .cmap, or the ONNX file `export --onnx` writes, which
// carries the same config and per-object arrays (as initializers named canomap/objectI/..., and
// the config in the metadata entry canomap_config), so that it alone serves for inference.
// InputError naming the file (and the entry) when it is not one, is truncated, or its arrays
// disagree in shape.
ModelFile readModelFile(const std::filesystem::path& path);

// Adds the model file's config and per-object arrays to an ONNX graph file (export --onnx).
void addModelDataToOnnx(const std::filesystem::path& onnx, const ModelFile& model);

// The network of a model file on libtorch (CPU; a CUDA device when libtorch has one).
class TorchNetwork {
 public:
  // bf16: the convolutions in bfloat16 under libtorch's CPU autocast (train --precision); the
  // output is float32 either way.
  explicit TorchNetwork(const ModelFile& model, bool bf16 = false);
  ~TorchNetwork();
  TorchNetwork(const TorchNetwork&) = delete;
  TorchNetwork& operator=(const TorchNetwork&) = delete;
  // `image`: [3, H, W] normalized RGB at the model's input size. Returns the output
  // [outputChannels, H/4, W/4], row-major.
  std::vector<float> run(const std::vector<float>& image) const;
  std::string device() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canomap
