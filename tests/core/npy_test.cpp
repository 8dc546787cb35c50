// Our .npy files against NumPy itself (Debian's python3-numpy), both directions.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "canomap/core/error.hpp"
#include "canomap/core/npy.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

namespace fs = std::filesystem;

// Runs `code` with Debian's python3 from `dir` (each test has its own: ctest runs them in parallel).
int python(const fs::path& dir, const std::string& code) {
  const fs::path script = dir / "check.py";
  std::ofstream(script) << code;
  return std::system(("/usr/bin/python3 " + script.string()).c_str());
}

TEST(Npy, NumpyReadsWhatWeWrite) {
  const fs::path dir = test::scratchDir("npy_write");
  std::vector<float> f32(6);
  for (int i = 0; i < 6; ++i) f32[i] = 0.5f * i;
  writeNpy(dir / "f32.npy", DType::Float32, {2, 3}, f32.data());
  std::vector<int32_t> i32 = {3, -1, 7};
  writeNpy(dir / "i32.npy", DType::Int32, {3}, i32.data());
  std::vector<_Float16> f16 = {_Float16(1.5f), _Float16(-2.25f), _Float16(65504.f), _Float16(0.f)};
  writeNpy(dir / "f16.npy", DType::Float16, {2, 2}, f16.data());
  MappedNpy mapped = MappedNpy::create(dir / "mapped.npy", DType::Float16, {3, 3});
  for (int i = 0; i < 9; ++i) mapped.as<_Float16>()[i] = _Float16(float(i));
  mapped.flush();
  const std::string d = dir.string();
  EXPECT_EQ(python(dir, "import numpy as np\n"
                   "a = np.load('" + d + "/f32.npy'); assert a.dtype == np.float32 and a.shape == (2, 3), a\n"
                   "assert (a.ravel() == np.arange(6) * 0.5).all()\n"
                   "b = np.load('" + d + "/i32.npy'); assert b.dtype == np.int32 and b.shape == (3,) and list(b) == [3, -1, 7]\n"
                   "c = np.load('" + d + "/f16.npy'); assert c.dtype == np.float16 and c.shape == (2, 2)\n"
                   "assert list(c.ravel()) == [1.5, -2.25, 65504.0, 0.0]\n"
                   "m = np.load('" + d + "/mapped.npy', mmap_mode='r'); assert m.shape == (3, 3) and m[2, 2] == 8\n"),
            0);
}

TEST(Npy, WeReadWhatNumpyWrites) {
  const fs::path dir = test::scratchDir("npy_read");
  ASSERT_EQ(python(dir, "import numpy as np\n"
                   "np.save('" + dir.string() + "/a.npy', np.arange(12, dtype=np.float64).reshape(3, 4))\n"
                   "np.save('" + dir.string() + "/b.npy', np.array([1, 2, 3], dtype=np.int64))\n"
                   "np.save('" + dir.string() + "/f.npy', np.asfortranarray(np.ones((2, 3))))\n"),
            0);
  NpyInfo info;
  const auto a = readNpy<double>(dir / "a.npy", &info);
  EXPECT_EQ(info.shape, (std::vector<int64_t>{3, 4}));
  EXPECT_EQ(a[11], 11.0);
  EXPECT_EQ(readNpy<int64_t>(dir / "b.npy")[2], 3);
  EXPECT_THROW(readNpy<double>(dir / "f.npy"), InputError);  // Fortran order is refused, not misread
}

TEST(Npy, TruncatedFilesAreInputErrors) {
  const fs::path dir = test::scratchDir("npy_trunc");
  std::vector<float> x(100, 1.f);
  writeNpy(dir / "x.npy", DType::Float32, {100}, x.data());
  fs::resize_file(dir / "x.npy", fs::file_size(dir / "x.npy") - 10);
  EXPECT_THROW(readNpyInfo(dir / "x.npy"), InputError);
  std::ofstream(dir / "junk.npy") << "not numpy";
  EXPECT_THROW(readNpyInfo(dir / "junk.npy"), InputError);
}

}  // namespace
}  // namespace canomap
