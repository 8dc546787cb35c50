// One error policy for every stage: exceptions that say what failed and where.
// The CLI turns them into a single line and a non-zero exit code.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace canomap {

// Base of all canomap errors.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A bad input: a file that is missing, unreadable or malformed, a field out of range.
// `file` and `field` may be empty when not applicable.
class InputError : public Error {
 public:
  InputError(const std::filesystem::path& file, const std::string& field, const std::string& what);
  const std::filesystem::path& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  std::filesystem::path file_;
  std::string field_;
};

// The user asked to stop (Ctrl-C). Finished work is kept where the stage supports resuming.
class Interrupted : public Error {
 public:
  Interrupted() : Error("interrupted") {}
};

}  // namespace canomap
