// NumPy .npy files (format 1.0/2.0), so users open every array with numpy.load.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace canomap {

enum class DType { Float16, Float32, Float64, Int32, Int64, UInt8 };

size_t dtypeSize(DType t);
std::string dtypeDescr(DType t);  // "<f2", "<f4", ...

struct NpyInfo {
  DType dtype = DType::Float32;
  std::vector<int64_t> shape;
  size_t data_offset = 0;  // bytes from the start of the file to the first element
  int64_t elementCount() const;
};

// Writes a C-order array atomically (temporary name, then rename).
void writeNpy(const std::filesystem::path& path, DType dtype, const std::vector<int64_t>& shape,
              const void* data);

// Parses the header; throws InputError naming the file when it is not a little-endian C-order .npy.
NpyInfo readNpyInfo(const std::filesystem::path& path);

// Reads the whole array, converting to T; throws InputError if the dtype is not convertible.
template <typename T>
std::vector<T> readNpy(const std::filesystem::path& path, NpyInfo* info = nullptr);

// A memory-mapped .npy file. create() makes a new file of the given shape (zero-filled, sparse
// on disk) for writing; open() maps an existing one read-only or read-write.
class MappedNpy {
 public:
  static MappedNpy create(const std::filesystem::path& path, DType dtype,
                          const std::vector<int64_t>& shape);
  static MappedNpy open(const std::filesystem::path& path, bool writable = false);

  MappedNpy(MappedNpy&&) noexcept;
  MappedNpy& operator=(MappedNpy&&) noexcept;
  ~MappedNpy();

  const NpyInfo& info() const { return info_; }
  void* data() { return data_; }
  const void* data() const { return data_; }
  template <typename T>
  T* as() { return static_cast<T*>(data_); }
  template <typename T>
  const T* as() const { return static_cast<const T*>(data_); }
  void flush();  // msync to disk

 private:
  MappedNpy() = default;
  NpyInfo info_;
  void* map_ = nullptr;
  size_t map_bytes_ = 0;
  void* data_ = nullptr;
};

}  // namespace canomap
