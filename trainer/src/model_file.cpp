#include "canomap/trainer/model_file.hpp"

#include <onnx/onnx_pb.h>

#include <cstring>
#include <fstream>
#include <functional>
#include <map>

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

// An array of a model file, whatever the container.
struct RawArray {
  enum Type { F32, I32, U8 } type = F32;
  std::vector<int64_t> dims;
  std::string bytes;
  const float* f32() const { return reinterpret_cast<const float*>(bytes.data()); }
  const int32_t* i32() const { return reinterpret_cast<const int32_t*>(bytes.data()); }
  int64_t count() const {
    int64_t n = 1;
    for (int64_t d : dims) n *= d;
    return n;
  }
};
using ArrayReader = std::function<bool(const std::string& key, RawArray& out)>;

const char* typeName(RawArray::Type t) { return t == RawArray::F32 ? "float32" : t == RawArray::I32 ? "int32" : "uint8"; }

RawArray need(const ArrayReader& read, const fs::path& file, const std::string& key, RawArray::Type type) {
  RawArray a;
  if (!read(key, a)) throw InputError(file, key, "missing: not a model file made by canomap export");
  if (a.type != type) throw InputError(file, key, std::string("expected ") + typeName(type));
  if (int64_t(a.bytes.size()) != a.count() * (type == RawArray::U8 ? 1 : 4)) throw InputError(file, key, "size does not match its shape (truncated?)");
  return a;
}

// Fills and checks a ModelFile from its arrays: the same rules for .cmap and ONNX files.
ModelFile modelFromArrays(const fs::path& file, const ArrayReader& read) {
  ModelFile m;
  m.path = file;
  const RawArray text = need(read, file, "canomap_config", RawArray::U8);
  try {
    m.config = json::parse(text.bytes);
    const trainer::ModelConfig network = trainer::modelConfigFromJson(m.config);  // also checks each object's lbo
    m.arch = network.arch;
    m.embedding_dim = network.embedding_dim;
    m.instance_mask = network.instance_mask;
    m.input_width = m.config.at("input").at(0).get<int>();
    m.input_height = m.config.at("input").at(1).get<int>();
    if (m.config.contains("augment") && m.config["augment"].value("crop_probability", 0.0) > 0) {
      const json& extent = m.config["augment"].at("crop_extent");
      m.crop_extent = (extent.at(0).get<double>() + extent.at(1).get<double>()) / 2;
    }
    for (const json& o : m.config.at("objects")) {
      ModelObject obj;
      obj.name = o.at("name").get<std::string>();
      obj.diameter_m = o.at("diameter_m").get<double>();
      obj.vertex_count = o.at("vertices").get<int64_t>();
      m.objects.push_back(std::move(obj));
    }
  } catch (const json::exception& e) {
    throw InputError(file, "canomap_config", std::string("malformed: ") + e.what());
  }
  if (m.objects.empty()) throw InputError(file, "canomap_config.objects", "no objects");
  if (m.input_width % 4 != 0 || m.input_height % 4 != 0 || m.input_width <= 0 || m.input_height <= 0)
    throw InputError(file, "canomap_config.input", "the input size must be a positive multiple of 4");
  for (size_t i = 0; i < m.objects.size(); ++i) {
    ModelObject& o = m.objects[i];
    const std::string prefix = "object" + std::to_string(i) + "/";
    const int64_t n = o.vertex_count;
    const RawArray E = need(read, file, prefix + "vertex_embeddings", RawArray::F32);
    if (E.dims != std::vector<int64_t>{n, m.embedding_dim})
      throw InputError(file, prefix + "vertex_embeddings", "expected [" + std::to_string(n) + ", " + std::to_string(m.embedding_dim) + "]");
    o.embeddings.assign(E.f32(), E.f32() + E.count());
    const RawArray V = need(read, file, prefix + "vertices", RawArray::F32);
    if (V.dims != std::vector<int64_t>{n, 3}) throw InputError(file, prefix + "vertices", "expected [" + std::to_string(n) + ", 3]");
    o.vertices.resize(n, 3);
    for (int64_t r = 0; r < n; ++r)
      for (int c = 0; c < 3; ++c) o.vertices(r, c) = V.f32()[r * 3 + c];
    const RawArray F = need(read, file, prefix + "faces", RawArray::I32);
    if (F.dims.size() != 2 || F.dims[1] != 3) throw InputError(file, prefix + "faces", "expected [F, 3]");
    o.faces.resize(F.dims[0], 3);
    if (!F.bytes.empty()) std::memcpy(o.faces.data(), F.i32(), F.bytes.size());
    if (o.faces.size() > 0 && (o.faces.minCoeff() < 0 || o.faces.maxCoeff() >= n)) throw InputError(file, prefix + "faces", "vertex index out of range");
    RawArray S;
    if (read(prefix + "symmetry", S)) {
      S = need(read, file, prefix + "symmetry", RawArray::I32);
      if (S.dims != std::vector<int64_t>{n}) throw InputError(file, prefix + "symmetry", "expected [N]");
      o.symmetry.assign(S.i32(), S.i32() + n);
      for (int32_t v : o.symmetry)
        if (v < 0 || v >= n) throw InputError(file, prefix + "symmetry", "vertex index out of range");
    }
  }
  return m;
}

ModelFile readCmap(const fs::path& cmap) {
  auto archive = openArchive(cmap);
  const ArrayReader read = [&](const std::string& key, RawArray& out) {
    torch::Tensor t;
    try {
      if (!archive.try_read(key, t)) return false;
    } catch (const c10::Error&) {
      throw InputError(cmap, key, "unreadable entry (truncated file?)");
    }
    t = t.contiguous();
    if (t.scalar_type() != torch::kFloat && t.scalar_type() != torch::kInt && t.scalar_type() != torch::kUInt8)
      throw InputError(cmap, key, "unexpected element type");
    out.type = t.scalar_type() == torch::kFloat ? RawArray::F32 : t.scalar_type() == torch::kInt ? RawArray::I32 : RawArray::U8;
    out.dims.assign(t.sizes().begin(), t.sizes().end());
    out.bytes.assign(static_cast<const char*>(t.data_ptr()), size_t(t.numel()) * t.element_size());
    return true;
  };
  return modelFromArrays(cmap, read);
}

constexpr const char* kOnnxPrefix = "canomap/";

onnx::ModelProto readOnnxProto(const fs::path& path) {
  onnx::ModelProto proto;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open");
  if (!proto.ParseFromIstream(&in)) throw InputError(path, "", "not a readable ONNX file (truncated?)");
  return proto;
}

ModelFile readOnnxModel(const fs::path& path) {
  const onnx::ModelProto proto = readOnnxProto(path);
  std::map<std::string, const onnx::TensorProto*> arrays;
  for (const auto& t : proto.graph().initializer())
    if (t.name().rfind(kOnnxPrefix, 0) == 0) arrays[t.name().substr(std::strlen(kOnnxPrefix))] = &t;
  std::string config;
  for (const auto& p : proto.metadata_props())
    if (p.key() == "canomap_config") config = p.value();
  if (config.empty()) throw InputError(path, "canomap_config", "missing: not an ONNX file made by canomap export");
  const ArrayReader read = [&](const std::string& key, RawArray& out) {
    if (key == "canomap_config") {
      out.type = RawArray::U8, out.dims = {int64_t(config.size())}, out.bytes = config;
      return true;
    }
    const auto it = arrays.find(key);
    if (it == arrays.end()) return false;
    const onnx::TensorProto& t = *it->second;
    const int type = t.data_type();
    if (type != onnx::TensorProto::FLOAT && type != onnx::TensorProto::INT32) throw InputError(path, key, "unexpected element type");
    out.type = type == onnx::TensorProto::FLOAT ? RawArray::F32 : RawArray::I32;
    out.dims.assign(t.dims().begin(), t.dims().end());
    out.bytes = t.raw_data();
    return true;
  };
  return modelFromArrays(path, read);
}

}  // namespace

ModelFile readModelFile(const fs::path& path) {
  if (!fs::exists(path)) throw InputError(path, "", "no such model file");
  return path.extension() == ".onnx" ? readOnnxModel(path) : readCmap(path);
}

void addModelDataToOnnx(const fs::path& onnx_path, const ModelFile& m) {
  onnx::ModelProto proto = readOnnxProto(onnx_path);
  auto* meta = proto.add_metadata_props();
  meta->set_key("canomap_config");
  meta->set_value(m.config.dump());
  auto add = [&](const std::string& key, int type, const std::vector<int64_t>& dims, const void* data, size_t bytes) {
    auto* t = proto.mutable_graph()->add_initializer();
    t->set_name(kOnnxPrefix + key);
    t->set_data_type(type);
    for (int64_t d : dims) t->add_dims(d);
    t->set_raw_data(std::string(static_cast<const char*>(data), bytes));
  };
  for (size_t i = 0; i < m.objects.size(); ++i) {
    const ModelObject& o = m.objects[i];
    const std::string prefix = "object" + std::to_string(i) + "/";
    const int64_t n = o.vertex_count;
    add(prefix + "vertex_embeddings", onnx::TensorProto::FLOAT, {n, m.embedding_dim}, o.embeddings.data(), o.embeddings.size() * 4);
    std::vector<float> v(static_cast<size_t>(n * 3));
    for (int64_t r = 0; r < n; ++r)
      for (int c = 0; c < 3; ++c) v[size_t(r * 3 + c)] = float(o.vertices(r, c));
    add(prefix + "vertices", onnx::TensorProto::FLOAT, {n, 3}, v.data(), v.size() * 4);
    add(prefix + "faces", onnx::TensorProto::INT32, {int64_t(o.faces.rows()), 3}, o.faces.data(), size_t(o.faces.size()) * 4);
    if (!o.symmetry.empty()) add(prefix + "symmetry", onnx::TensorProto::INT32, {n}, o.symmetry.data(), o.symmetry.size() * 4);
  }
  std::ofstream out(onnx_path, std::ios::binary | std::ios::trunc);
  if (!out || !proto.SerializeToOstream(&out)) throw Error("cannot write " + onnx_path.string());
}

struct TorchNetwork::Impl {
  trainer::CseNet net{nullptr};
  torch::Device device{torch::kCPU};
  int width = 0, height = 0;
  bool bf16 = false;
};

TorchNetwork::TorchNetwork(const ModelFile& model, bool bf16) : impl_(std::make_unique<Impl>()) {
  impl_->net = trainer::CseNet(trainer::modelConfigFromJson(model.config));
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
  impl_->bf16 = bf16 && impl_->device.is_cpu();  // the CPU's autocast; a GPU runs float32
  impl_->width = model.input_width, impl_->height = model.input_height;
}

TorchNetwork::~TorchNetwork() = default;

std::string TorchNetwork::device() const { return impl_->device.str() + (impl_->bf16 ? ", bfloat16" : ""); }

std::vector<float> TorchNetwork::run(const std::vector<float>& image) const {
  torch::NoGradGuard no_grad;
  const int W = impl_->width, H = impl_->height;
  if (image.size() != size_t(3) * W * H) throw Error("TorchNetwork::run: image of the wrong size");
  const auto input = torch::from_blob(const_cast<float*>(image.data()), {1, 3, H, W}, torch::kFloat).to(impl_->device);
  torch::Tensor out;
  {
    const trainer::CpuBf16Autocast bf16(impl_->bf16);
    out = impl_->net->forward(input);
  }
  out = out.to(torch::kCPU, torch::kFloat).contiguous();
  return std::vector<float>(out.data_ptr<float>(), out.data_ptr<float>() + out.numel());
}

}  // namespace canomap
