#include "bundle.hpp"

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "canomap/prepare/prepare.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/mesh_io.hpp"

namespace canomap::detail {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {
constexpr const char* kResumeFile = "resume.json";
constexpr const char* kBatchFile = "geodesics.batches";

std::string textureName(const Material& m, size_t i) {
  std::string ext = m.texture_extension.empty() ? ".png" : m.texture_extension;
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return "texture_" + std::to_string(i) + ext;
}
}  // namespace

PartialBundle::PartialBundle(fs::path partial, const std::string& signature, bool resume) : dir_(std::move(partial)) {
  if (fs::exists(dir_)) {
    bool matches = false;
    if (resume && fs::exists(dir_ / kResumeFile)) {
      try {
        matches = json::parse(readFile(dir_ / kResumeFile)).value("signature", "") == signature;
      } catch (const std::exception&) {
        matches = false;
      }
    }
    if (matches) resumed_ = true;
    else fs::remove_all(dir_);
  }
  fs::create_directories(dir_);
  if (!resumed_) writeFileAtomic(dir_ / kResumeFile, json{{"signature", signature}}.dump(2) + "\n");
}

MappedNpy PartialBundle::geodesics(int64_t n) {
  const fs::path path = dir_ / "geodesics.npy";
  if (resumed_ && fs::exists(path)) {
    try {
      MappedNpy m = MappedNpy::open(path, true);
      if (m.info().dtype == DType::Float16 && m.info().shape == std::vector<int64_t>{n, n}) return m;
    } catch (const InputError&) {
    }
  }
  fs::remove(dir_ / kBatchFile);
  return MappedNpy::create(path, DType::Float16, {n, n});
}

std::vector<uint8_t> PartialBundle::finishedBatches(int count) const {
  std::vector<uint8_t> done(count, 0);
  if (!resumed_ || !fs::exists(dir_ / kBatchFile)) return done;
  const std::string bytes = readFile(dir_ / kBatchFile);
  if (static_cast<int>(bytes.size()) != count) return done;
  for (int i = 0; i < count; ++i) done[i] = bytes[i] == '1';
  return done;
}

void PartialBundle::saveFinishedBatches(MappedNpy& geodesics, const std::vector<uint8_t>& done) {
  geodesics.flush();  // the rows must be on disk before they are marked finished
  std::string bytes(done.size(), '0');
  for (size_t i = 0; i < done.size(); ++i)
    if (done[i]) bytes[i] = '1';
  writeFileAtomic(dir_ / kBatchFile, bytes);
}

bool PartialBundle::hasResumableWork() const { return fs::exists(dir_ / kBatchFile); }

void PartialBundle::finish(json info, const fs::path& final_dir, bool overwrite) {
  fs::remove(dir_ / kResumeFile);
  fs::remove(dir_ / kBatchFile);
  json files = json::object();
  std::vector<fs::path> paths;
  for (const auto& e : fs::recursive_directory_iterator(dir_))
    if (e.is_regular_file()) paths.push_back(fs::relative(e.path(), dir_));
  std::sort(paths.begin(), paths.end());
  for (const auto& p : paths) files[p.generic_string()] = {{"bytes", fs::file_size(dir_ / p)}, {"sha256", sha256File(dir_ / p)}};
  info["files"] = files;
  writeFileAtomic(dir_ / "object.json", info.dump(2) + "\n");
  if (fs::exists(final_dir)) {
    if (!overwrite) throw InputError(final_dir, "-o", "already exists (pass --force to replace it)");
    const fs::path old = fs::path(final_dir.string() + ".old-" + std::to_string(::getpid()));
    fs::rename(final_dir, old);
    fs::rename(dir_, final_dir);
    fs::remove_all(old);
  } else {
    if (final_dir.has_parent_path()) fs::create_directories(final_dir.parent_path());
    fs::rename(dir_, final_dir);
  }
}

void PartialBundle::discard() noexcept {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

void writeRenderMesh(const fs::path& bundle_dir, const TriangleMesh& render) {
  const fs::path dir = bundle_dir / "render";
  fs::create_directories(dir);
  for (size_t i = 0; i < render.materials.size(); ++i) {
    const Material& m = render.materials[i];
    if (!m.hasTexture()) continue;
    const fs::path target = dir / textureName(m, i);
    if (!m.texture_bytes.empty()) writeFileAtomic(target, std::string(m.texture_bytes.begin(), m.texture_bytes.end()));
    else writeFileAtomic(target, readFile(m.texture_file));
  }
  writePly(dir / "mesh.ply", render);
}

json renderJson(const TriangleMesh& render) {
  json materials = json::array();
  for (size_t i = 0; i < render.materials.size(); ++i) {
    const Material& m = render.materials[i];
    materials.push_back({{"name", m.name},
                         {"base_color", {m.base_color[0], m.base_color[1], m.base_color[2], m.base_color[3]}},
                         {"texture", m.hasTexture() ? json("render/" + textureName(m, i)) : json(nullptr)}});
  }
  return {{"mesh", "render/mesh.ply"}, {"vertices", render.vertexCount()}, {"faces", render.faceCount()},
          {"has_uv", render.hasUv()}, {"has_vertex_colors", render.hasColors()},
          {"face_material_property", render.materials.size() > 1 ? json("material") : json(nullptr)}, {"materials", materials}};
}

}  // namespace canomap::detail
