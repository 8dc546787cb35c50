// The object bundle on disk: a partial folder that becomes the bundle by one rename.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "canomap/core/mesh.hpp"
#include "canomap/core/npy.hpp"

namespace canomap::detail {

class PartialBundle {
 public:
  // Opens `partial` for a run with this signature: reuses it when `resume` and the signature
  // matches (same scan, same options, same tool), otherwise starts it afresh.
  PartialBundle(std::filesystem::path partial, const std::string& signature, bool resume);
  const std::filesystem::path& dir() const { return dir_; }
  bool resumed() const { return resumed_; }

  MappedNpy geodesics(int64_t n);  // reopened when resuming, else created
  std::vector<uint8_t> finishedBatches(int count) const;
  // Flushes the geodesic rows to disk, then records which batches they complete.
  void saveFinishedBatches(MappedNpy& geodesics, const std::vector<uint8_t>& done);
  bool hasResumableWork() const;

  // Writes object.json (with every file's size and SHA-256) and renames the folder to `final_dir`.
  void finish(nlohmann::ordered_json info, const std::filesystem::path& final_dir, bool overwrite);
  void discard() noexcept;

 private:
  std::filesystem::path dir_;
  bool resumed_ = false;
};

void writeRenderMesh(const std::filesystem::path& bundle_dir, const TriangleMesh& render);
nlohmann::ordered_json renderJson(const TriangleMesh& render);

}  // namespace canomap::detail
