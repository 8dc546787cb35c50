#include "canomap/trainer/model_file.hpp"

#include <cstring>

#include "canomap/core/error.hpp"
#include "model.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

torch::serialize::InputArchive openArchive(const fs::path& cmap) {
  if (!fs::exists(cmap)) throw InputError(cmap, "", "no such model file");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(cmap.string(), torch::kCPU);
  } catch (const c10::Error& e) {
    const std::string what = e.what_without_backtrace();
    throw InputError(cmap, "", "not a readable canomap model file (truncated or foreign?): " + what.substr(0, what.find('\n')));
  }
  return archive;
}

torch::Tensor entry(torch::serialize::InputArchive& archive, const fs::path& cmap, const std::string& key) {
  torch::Tensor t;
  bool found = false;
  try {
    found = archive.try_read(key, t);
  } catch (const c10::Error& e) {
    throw InputError(cmap, key, "unreadable entry (truncated file?)");
  }
  if (!found) throw InputError(cmap, key, "missing: not a model file made by canomap export");
  return t.contiguous();
}

trainer::ModelConfig networkConfig(const ModelFile& m) {
  trainer::ModelConfig mc;
  mc.arch = m.arch;
  mc.embedding_dim = m.embedding_dim;
  mc.objects = m.objectCount();
  for (const json& o : m.config.at("objects")) mc.lbo_dims.push_back(o.at("lbo").get<int>());
  return mc;
}

}  // namespace

ModelFile readModelFile(const fs::path& cmap) {
  auto archive = openArchive(cmap);
  ModelFile m;
  m.path = cmap;
  const torch::Tensor text = entry(archive, cmap, "canomap_config");
  if (text.scalar_type() != torch::kUInt8) throw InputError(cmap, "canomap_config", "expected the config as bytes");
  try {
    m.config = json::parse(std::string(reinterpret_cast<const char*>(text.data_ptr<uint8_t>()), size_t(text.numel())));
    m.arch = m.config.at("config").get<std::string>();
    m.input_width = m.config.at("input").at(0).get<int>();
    m.input_height = m.config.at("input").at(1).get<int>();
    m.embedding_dim = m.config.at("embedding_dim").get<int>();
    for (const json& o : m.config.at("objects")) {
      ModelObject obj;
      obj.name = o.at("name").get<std::string>();
      obj.diameter_m = o.at("diameter_m").get<double>();
      obj.vertex_count = o.at("vertices").get<int64_t>();
      o.at("lbo").get<int>();
      m.objects.push_back(std::move(obj));
    }
  } catch (const json::exception& e) {
    throw InputError(cmap, "canomap_config", std::string("malformed: ") + e.what());
  }
  if (m.objects.empty()) throw InputError(cmap, "canomap_config.objects", "no objects");
  if (m.input_width % 4 != 0 || m.input_height % 4 != 0 || m.input_width <= 0 || m.input_height <= 0)
    throw InputError(cmap, "canomap_config.input", "the input size must be a positive multiple of 4");
  for (size_t i = 0; i < m.objects.size(); ++i) {
    ModelObject& o = m.objects[i];
    const std::string prefix = "object" + std::to_string(i) + "/";
    const int64_t n = o.vertex_count;
    const torch::Tensor E = entry(archive, cmap, prefix + "vertex_embeddings");
    if (E.dim() != 2 || E.size(0) != n || E.size(1) != m.embedding_dim || E.scalar_type() != torch::kFloat)
      throw InputError(cmap, prefix + "vertex_embeddings", "expected [" + std::to_string(n) + ", " + std::to_string(m.embedding_dim) + "] float32");
    o.embeddings.assign(E.data_ptr<float>(), E.data_ptr<float>() + E.numel());
    const torch::Tensor V = entry(archive, cmap, prefix + "vertices");
    if (V.dim() != 2 || V.size(0) != n || V.size(1) != 3 || V.scalar_type() != torch::kFloat)
      throw InputError(cmap, prefix + "vertices", "expected [" + std::to_string(n) + ", 3] float32");
    o.vertices.resize(n, 3);
    for (int64_t r = 0; r < n; ++r)
      for (int c = 0; c < 3; ++c) o.vertices(r, c) = V.data_ptr<float>()[r * 3 + c];
    const torch::Tensor F = entry(archive, cmap, prefix + "faces");
    if (F.dim() != 2 || F.size(1) != 3 || F.scalar_type() != torch::kInt) throw InputError(cmap, prefix + "faces", "expected [F, 3] int32");
    o.faces.resize(F.size(0), 3);
    std::memcpy(o.faces.data(), F.data_ptr<int32_t>(), size_t(F.numel()) * sizeof(int32_t));
    if (o.faces.size() > 0 && (o.faces.minCoeff() < 0 || o.faces.maxCoeff() >= n)) throw InputError(cmap, prefix + "faces", "vertex index out of range");
    torch::Tensor S;
    if (archive.try_read(prefix + "symmetry", S)) {
      S = S.contiguous();
      if (S.dim() != 1 || S.size(0) != n || S.scalar_type() != torch::kInt) throw InputError(cmap, prefix + "symmetry", "expected [N] int32");
      o.symmetry.assign(S.data_ptr<int32_t>(), S.data_ptr<int32_t>() + n);
      for (int32_t s : o.symmetry)
        if (s < 0 || s >= n) throw InputError(cmap, prefix + "symmetry", "vertex index out of range");
    }
  }
  return m;
}

struct TorchNetwork::Impl {
  trainer::CseNet net{nullptr};
  torch::Device device{torch::kCPU};
  int width = 0, height = 0;
};

TorchNetwork::TorchNetwork(const ModelFile& model) : impl_(std::make_unique<Impl>()) {
  impl_->net = trainer::CseNet(networkConfig(model));
  auto archive = openArchive(model.path);
  try {
    impl_->net->load(archive);
  } catch (const c10::Error& e) {
    const std::string what = e.what_without_backtrace();
    throw InputError(model.path, "weights", "do not match the config's network: " + what.substr(0, what.find('\n')));
  }
  impl_->net->eval();
  if (torch::cuda::is_available()) impl_->device = torch::Device(torch::kCUDA);
  impl_->net->to(impl_->device);
  impl_->width = model.input_width, impl_->height = model.input_height;
}

TorchNetwork::~TorchNetwork() = default;

std::string TorchNetwork::device() const { return impl_->device.str(); }

std::vector<float> TorchNetwork::run(const std::vector<float>& image) const {
  torch::NoGradGuard no_grad;
  const int W = impl_->width, H = impl_->height;
  if (image.size() != size_t(3) * W * H) throw Error("TorchNetwork::run: image of the wrong size");
  const auto input = torch::from_blob(const_cast<float*>(image.data()), {1, 3, H, W}, torch::kFloat).to(impl_->device);
  const auto out = impl_->net->forward(input).to(torch::kCPU).contiguous();
  return std::vector<float>(out.data_ptr<float>(), out.data_ptr<float>() + out.numel());
}

}  // namespace canomap
