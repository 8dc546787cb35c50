// DATA/canomap/objects.json: which object bundles a dataset was made from, recorded so that the
// dataset and the bundles can move. Each object is recorded by content (the SHA-256 of its
// object.json, which lists every file's checksum; its name; its vertex counts) and by where it was
// (relative to the dataset, and absolute). Readers find each bundle again in this order: a
// location the user gave (--bundle NAME=DIR), the relative path, the absolute one; a bundle found
// there with another checksum is refused, never used.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace canomap {

class ObjectBundle;

struct DatasetObjectRecord {
  int obj_id = 0;  // BOP obj_id, 1-based
  std::string name;
  std::string object_json_sha256;  // empty in datasets made before it was recorded
  int64_t render_vertices = 0, canonical_vertices = 0;
  std::filesystem::path bundle;  // where it was found (absolute)
};

// Where moved bundles are, by object name. From --bundle values "NAME=DIR" or "DIR" (named as
// the bundle in DIR says); InputError naming the flag for a malformed value or a repeated name.
using BundleLocations = std::map<std::string, std::filesystem::path>;
BundleLocations parseBundleLocations(const std::vector<std::string>& values, const std::string& flag = "--bundle");

// The objects.json record of one object of a dataset in `data_dir`.
nlohmann::json datasetObjectJson(const ObjectBundle& bundle, int obj_id, int64_t render_vertices, const std::filesystem::path& data_dir);

// The records of `data_dir`/canomap/objects.json with each bundle found (see the top). InputError
// naming the file and field when a bundle is missing or is another one than the dataset's.
std::vector<DatasetObjectRecord> readDatasetObjects(const std::filesystem::path& data_dir, const BundleLocations& locations = {});

// The splits `data_dir`/canomap/objects.json's settings record: the split, then the deformed split
// when the dataset was made with one (generate --deformed-split). The folders may not exist.
std::vector<std::string> datasetSplits(const std::filesystem::path& data_dir);

// What says which objects a dataset holds, without where their bundles were: compared between
// shards and between a resumed run and its dataset.
nlohmann::json objectIdentities(const nlohmann::json& objects);

// `objects` rewritten for a dataset in `data_dir` with the bundles found for them.
nlohmann::json relocatedObjects(const std::vector<DatasetObjectRecord>& records, const std::filesystem::path& data_dir);

}  // namespace canomap
