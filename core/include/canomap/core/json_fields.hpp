// Strict reading of JSON configs and specs: every getter names the file and the dotted field in
// its error, and finish() rejects keys nobody asked for (a typo is an error, never a silent default).
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace canomap {

nlohmann::json readJsonFile(const std::filesystem::path& file);  // InputError on parse failure (with line)

class JsonFields {
 public:
  // Keeps its own copy of `object`; nested fields share it.
  JsonFields(nlohmann::json object, std::filesystem::path file, std::string prefix = "");

  bool has(const std::string& key) const;
  const nlohmann::json& raw(const std::string& key);  // required, any type
  double number(const std::string& key);
  double number(const std::string& key, double fallback, std::optional<double> min = {}, std::optional<double> max = {});
  int64_t integer(const std::string& key);
  int64_t integer(const std::string& key, int64_t fallback, std::optional<int64_t> min = {}, std::optional<int64_t> max = {});
  bool boolean(const std::string& key, bool fallback);
  std::string string(const std::string& key);
  std::string string(const std::string& key, const std::string& fallback, const std::vector<std::string>& allowed = {});
  std::vector<double> numbers(const std::string& key, size_t count);  // an array of exactly `count` numbers
  std::vector<double> numbers(const std::string& key, size_t count, const std::vector<double>& fallback);
  std::vector<std::string> strings(const std::string& key, const std::vector<std::string>& fallback);
  // A [min, max] pair with min <= max, inside [lo, hi].
  std::pair<double, double> range(const std::string& key, std::pair<double, double> fallback, double lo, double hi);
  JsonFields object(const std::string& key);  // a nested object (empty if absent)
  std::vector<JsonFields> objects(const std::string& key);  // an array of objects (empty if absent)

  // Throws naming the first key that was never read.
  void finish() const;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  const std::filesystem::path& file() const { return file_; }

 private:
  JsonFields(std::shared_ptr<const nlohmann::json> root, const nlohmann::json* node, std::filesystem::path file, std::string prefix);
  const nlohmann::json* find(const std::string& key);
  std::shared_ptr<const nlohmann::json> root_;
  const nlohmann::json& j_;
  std::filesystem::path file_;
  std::string prefix_;
  std::set<std::string> used_;
};

}  // namespace canomap
