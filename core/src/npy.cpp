#include "canomap/core/npy.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <regex>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"

namespace canomap {

namespace fs = std::filesystem;

size_t dtypeSize(DType t) {
  switch (t) {
    case DType::Float16: return 2;
    case DType::Float32: return 4;
    case DType::Float64: return 8;
    case DType::Int32: return 4;
    case DType::Int64: return 8;
    case DType::UInt8: return 1;
  }
  return 0;
}

std::string dtypeDescr(DType t) {
  switch (t) {
    case DType::Float16: return "<f2";
    case DType::Float32: return "<f4";
    case DType::Float64: return "<f8";
    case DType::Int32: return "<i4";
    case DType::Int64: return "<i8";
    case DType::UInt8: return "|u1";
  }
  return "";
}

int64_t NpyInfo::elementCount() const {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  return n;
}

namespace {

std::string makeHeader(DType dtype, const std::vector<int64_t>& shape) {
  std::string dict = "{'descr': '" + dtypeDescr(dtype) + "', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < shape.size(); ++i) {
    dict += std::to_string(shape[i]);
    if (shape.size() == 1) dict += ",";  // NumPy's 1-tuple "(n,)"
    else if (i + 1 < shape.size()) dict += ", ";
  }
  dict += "), }";
  // Pad so that magic(6) + version(2) + length(2) + dict + '\n' is a multiple of 64 (as NumPy does).
  const size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string header("\x93NUMPY\x01\x00", 8);
  const uint16_t len = static_cast<uint16_t>(dict.size());
  header += static_cast<char>(len & 0xff);
  header += static_cast<char>(len >> 8);
  return header + dict;
}

DType parseDescr(const fs::path& path, const std::string& d) {
  if (d == "<f2") return DType::Float16;
  if (d == "<f4") return DType::Float32;
  if (d == "<f8") return DType::Float64;
  if (d == "<i4") return DType::Int32;
  if (d == "<i8") return DType::Int64;
  if (d == "|u1" || d == "<u1") return DType::UInt8;
  throw InputError(path, "descr", "unsupported dtype '" + d + "'");
}

NpyInfo parseHeader(const fs::path& path, const char* bytes, size_t available) {
  if (available < 10 || std::memcmp(bytes, "\x93NUMPY", 6) != 0) throw InputError(path, "", "not a .npy file");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len = 0, prefix = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    prefix = 10;
  } else if (major == 2 || major == 3) {
    if (available < 12) throw InputError(path, "", "truncated .npy header");
    uint32_t l;
    std::memcpy(&l, bytes + 8, 4);
    header_len = l;
    prefix = 12;
  } else {
    throw InputError(path, "", "unsupported .npy version " + std::to_string(major));
  }
  if (available < prefix + header_len) throw InputError(path, "", "truncated .npy header");
  const std::string dict(bytes + prefix, header_len);
  std::smatch m;
  static const std::regex descr_re(R"('descr'\s*:\s*'([^']+)')"), fortran_re(R"('fortran_order'\s*:\s*(True|False))"),
      shape_re(R"('shape'\s*:\s*\(([^)]*)\))");
  if (!std::regex_search(dict, m, descr_re)) throw InputError(path, "descr", "missing in .npy header");
  NpyInfo info;
  info.dtype = parseDescr(path, m[1]);
  if (!std::regex_search(dict, m, fortran_re)) throw InputError(path, "fortran_order", "missing in .npy header");
  if (m[1] == "True") throw InputError(path, "fortran_order", "Fortran-order arrays are not supported");
  if (!std::regex_search(dict, m, shape_re)) throw InputError(path, "shape", "missing in .npy header");
  const std::string dims = m[1];
  static const std::regex int_re(R"(\d+)");
  for (auto it = std::sregex_iterator(dims.begin(), dims.end(), int_re); it != std::sregex_iterator(); ++it)
    info.shape.push_back(std::stoll(it->str()));
  info.data_offset = prefix + header_len;
  return info;
}

}  // namespace

void writeNpy(const fs::path& path, DType dtype, const std::vector<int64_t>& shape, const void* data) {
  std::string bytes = makeHeader(dtype, shape);
  NpyInfo info;
  info.shape = shape;
  const size_t n = static_cast<size_t>(info.elementCount()) * dtypeSize(dtype);
  bytes.append(static_cast<const char*>(data), n);
  writeFileAtomic(path, bytes);
}

NpyInfo readNpyInfo(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", fs::exists(path) ? "cannot be read" : "does not exist");
  std::vector<char> head(65536 + 12);
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  NpyInfo info = parseHeader(path, head.data(), static_cast<size_t>(in.gcount()));
  const auto expected = info.data_offset + static_cast<size_t>(info.elementCount()) * dtypeSize(info.dtype);
  if (fs::file_size(path) < expected) throw InputError(path, "", "truncated .npy data");
  return info;
}

template <typename T>
std::vector<T> readNpy(const fs::path& path, NpyInfo* info_out) {
  const NpyInfo info = readNpyInfo(path);
  const std::string bytes = readFile(path);
  const char* p = bytes.data() + info.data_offset;
  const auto n = static_cast<size_t>(info.elementCount());
  std::vector<T> out(n);
  auto convert = [&](auto tag) {
    using S = decltype(tag);
    for (size_t i = 0; i < n; ++i) {
      S s;
      std::memcpy(&s, p + i * sizeof(S), sizeof(S));
      out[i] = static_cast<T>(s);
    }
  };
  switch (info.dtype) {
    case DType::Float16: convert(_Float16{}); break;
    case DType::Float32: convert(float{}); break;
    case DType::Float64: convert(double{}); break;
    case DType::Int32: convert(int32_t{}); break;
    case DType::Int64: convert(int64_t{}); break;
    case DType::UInt8: convert(uint8_t{}); break;
  }
  if (info_out) *info_out = info;
  return out;
}

template std::vector<float> readNpy<float>(const fs::path&, NpyInfo*);
template std::vector<double> readNpy<double>(const fs::path&, NpyInfo*);
template std::vector<int32_t> readNpy<int32_t>(const fs::path&, NpyInfo*);
template std::vector<int64_t> readNpy<int64_t>(const fs::path&, NpyInfo*);

MappedNpy MappedNpy::create(const fs::path& path, DType dtype, const std::vector<int64_t>& shape) {
  const std::string header = makeHeader(dtype, shape);
  NpyInfo info;
  info.dtype = dtype;
  info.shape = shape;
  info.data_offset = header.size();
  const size_t total = header.size() + static_cast<size_t>(info.elementCount()) * dtypeSize(dtype);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw Error("cannot create " + path.string() + ": " + std::strerror(errno));
  // Reserve the blocks now: a sparse file (ftruncate) on a full disk fails only when a page of
  // the mapping is first written, as SIGBUS minutes later.
  const int reserved = ::posix_fallocate(fd, 0, static_cast<off_t>(total));
  if (reserved != 0) {
    ::close(fd);
    std::error_code ec;
    std::filesystem::remove(path, ec);
    throw Error("cannot reserve " + std::to_string(total) + " bytes for " + path.string() + ": " + std::strerror(reserved) +
                (reserved == ENOSPC ? " (not enough disk space)" : ""));
  }
  if (::pwrite(fd, header.data(), header.size(), 0) != static_cast<ssize_t>(header.size())) {
    ::close(fd);
    throw Error("cannot write the header of " + path.string() + " (disk full?)");
  }
  ::close(fd);
  MappedNpy m = open(path, true);
  return m;
}

MappedNpy MappedNpy::open(const fs::path& path, bool writable) {
  MappedNpy m;
  m.info_ = readNpyInfo(path);
  const int fd = ::open(path.c_str(), writable ? O_RDWR : O_RDONLY);
  if (fd < 0) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
  m.map_bytes_ = m.info_.data_offset + static_cast<size_t>(m.info_.elementCount()) * dtypeSize(m.info_.dtype);
  m.map_ = ::mmap(nullptr, m.map_bytes_, writable ? PROT_READ | PROT_WRITE : PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (m.map_ == MAP_FAILED) {
    m.map_ = nullptr;
    throw InputError(path, "", std::string("cannot map: ") + std::strerror(errno));
  }
  m.data_ = static_cast<char*>(m.map_) + m.info_.data_offset;
  return m;
}

MappedNpy::MappedNpy(MappedNpy&& o) noexcept { *this = std::move(o); }
MappedNpy& MappedNpy::operator=(MappedNpy&& o) noexcept {
  std::swap(info_, o.info_);
  std::swap(map_, o.map_);
  std::swap(map_bytes_, o.map_bytes_);
  std::swap(data_, o.data_);
  return *this;
}
MappedNpy::~MappedNpy() {
  if (map_) ::munmap(map_, map_bytes_);
}
void MappedNpy::flush() {
  if (map_ && ::msync(map_, map_bytes_, MS_SYNC) != 0) throw Error(std::string("msync failed: ") + std::strerror(errno));
}

}  // namespace canomap
