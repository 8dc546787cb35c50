#include "canomap/core/error.hpp"

namespace canomap {

namespace {
std::string describe(const std::filesystem::path& file, const std::string& field, const std::string& what) {
  std::string s;
  if (!file.empty()) s += file.string() + ": ";
  if (!field.empty()) s += field + ": ";
  return s + what;
}
}  // namespace

InputError::InputError(const std::filesystem::path& file, const std::string& field, const std::string& what)
    : Error(describe(file, field, what)), file_(file), field_(field) {}

}  // namespace canomap
