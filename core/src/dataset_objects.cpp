#include "canomap/core/dataset_objects.hpp"

#include "canomap/core/bundle.hpp"
#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/json_fields.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;

BundleLocations parseBundleLocations(const std::vector<std::string>& values, const std::string& flag) {
  BundleLocations out;
  for (const std::string& v : values) {
    const size_t eq = v.find('=');
    std::string name = eq == std::string::npos ? "" : v.substr(0, eq);
    const fs::path dir = eq == std::string::npos ? v : v.substr(eq + 1);
    if (dir.empty() || (eq != std::string::npos && name.empty())) throw InputError("", flag, "expected NAME=DIR or DIR, got '" + v + "'");
    if (!fs::is_directory(dir)) throw InputError("", flag, dir.string() + " is not a folder");
    if (name.empty()) name = ObjectBundle::open(dir).name();
    if (out.count(name)) throw InputError("", flag, "two bundles for " + name);
    out[name] = fs::absolute(dir).lexically_normal();
  }
  return out;
}

json datasetObjectJson(const ObjectBundle& bundle, int obj_id, int64_t render_vertices, const fs::path& data_dir) {
  const fs::path absolute = fs::absolute(bundle.dir()).lexically_normal();
  const fs::path relative = absolute.lexically_relative(fs::absolute(data_dir).lexically_normal());
  return {{"obj_id", obj_id},
          {"name", bundle.name()},
          {"object_json_sha256", sha256File(bundle.dir() / "object.json")},
          {"render_vertices", render_vertices},
          {"canonical_vertices", bundle.vertexCount()},
          {"bundle", relative.empty() ? absolute.string() : relative.string()},
          {"bundle_absolute", absolute.string()}};
}

std::vector<DatasetObjectRecord> readDatasetObjects(const fs::path& data_dir, const BundleLocations& locations) {
  const fs::path file = data_dir / "canomap" / "objects.json";
  if (!fs::exists(file)) throw InputError(file, "", "missing: not a dataset made by canomap generate");
  JsonFields top(readJsonFile(file), file);
  std::vector<DatasetObjectRecord> records;
  for (JsonFields o : top.objects("objects")) {
    DatasetObjectRecord r;
    r.obj_id = int(o.integer("obj_id"));
    if (r.obj_id < 1) o.fail("obj_id", "must be at least 1");
    r.name = o.string("name");
    r.object_json_sha256 = o.string("object_json_sha256", "");
    r.render_vertices = o.integer("render_vertices");
    r.canonical_vertices = o.integer("canonical_vertices");
    const fs::path recorded = o.string("bundle");
    const fs::path absolute = o.string("bundle_absolute", "");
    o.finish();

    std::vector<fs::path> candidates;
    if (auto it = locations.find(r.name); it != locations.end()) candidates = {it->second};
    else {
      candidates.push_back(recorded.is_absolute() ? recorded : (fs::absolute(data_dir) / recorded).lexically_normal());
      if (!absolute.empty() && absolute != candidates[0]) candidates.push_back(absolute);
    }
    std::string mismatch;
    for (const fs::path& c : candidates) {
      if (!fs::exists(c / "object.json")) continue;
      if (r.object_json_sha256.empty()) {  // an older dataset: the vertex count is all there is to compare
        if (ObjectBundle::open(c).vertexCount() == r.canonical_vertices) r.bundle = c;
        else mismatch = c.string() + " has another canonical vertex count";
      } else if (sha256File(c / "object.json") == r.object_json_sha256) {
        r.bundle = c;
      } else {
        mismatch = c.string() + " is another bundle of " + r.name + " than the dataset was made with (its object.json differs)";
      }
      if (!r.bundle.empty()) break;
    }
    if (r.bundle.empty()) {
      std::string where;
      for (const fs::path& c : candidates) where += (where.empty() ? "" : " or ") + c.string();
      if (!mismatch.empty()) throw InputError(file, o.path("object_json_sha256"), mismatch + "; pass --bundle " + r.name + "=DIR with the dataset's bundle");
      throw InputError(file, o.path("bundle"), "the bundle of " + r.name + " is not at " + where + "; pass --bundle " + r.name + "=DIR");
    }
    for (const DatasetObjectRecord& before : records)
      if (before.obj_id == r.obj_id || before.name == r.name) o.fail("obj_id", "two objects share obj_id " + std::to_string(r.obj_id) + " or name " + r.name);
    records.push_back(std::move(r));
  }
  return records;
}

std::vector<std::string> datasetSplits(const fs::path& data_dir) {
  const fs::path file = data_dir / "canomap" / "objects.json";
  if (!fs::exists(file)) throw InputError(file, "", "missing: not a dataset made by canomap generate");
  JsonFields settings = JsonFields(readJsonFile(file), file).object("settings");
  std::vector<std::string> splits{settings.string("split", "train_pbr")};
  if (settings.has("deformed_split")) splits.push_back(settings.string("deformed_split"));
  return splits;
}

json objectIdentities(const json& objects) {
  json out = json::array();
  if (!objects.is_array()) return out;
  for (const json& o : objects) {
    json id = o;
    if (id.is_object()) {
      id.erase("bundle");
      id.erase("bundle_absolute");
    }
    out.push_back(id);
  }
  return out;
}

json relocatedObjects(const std::vector<DatasetObjectRecord>& records, const fs::path& data_dir) {
  json out = json::array();
  for (const DatasetObjectRecord& r : records) {
    const fs::path relative = r.bundle.lexically_relative(fs::absolute(data_dir).lexically_normal());
    json j = {{"obj_id", r.obj_id},         {"name", r.name}, {"render_vertices", r.render_vertices}, {"canonical_vertices", r.canonical_vertices},
              {"bundle", relative.empty() ? r.bundle.string() : relative.string()}, {"bundle_absolute", r.bundle.string()}};
    if (!r.object_json_sha256.empty()) j["object_json_sha256"] = r.object_json_sha256;
    out.push_back(j);
  }
  return out;
}

}  // namespace canomap
