#include "test_meshes.hpp"

#include "canomap/core/bundle.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

namespace canomap::test {

int64_t infiniteGeodesics(const std::filesystem::path& bundle_dir) {
  const auto geodesics = ObjectBundle::open(bundle_dir).geodesics();
  std::vector<float> row(static_cast<size_t>(geodesics->size()));
  int64_t infinite = 0;
  for (int32_t a = 0; a < geodesics->size(); ++a) {
    geodesics->row(a, row.data());
    infinite += std::count_if(row.begin(), row.end(), [](float x) { return !std::isfinite(x); });
  }
  return infinite;
}

TriangleMesh icosphere(int level, double radius) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return midpoint[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int a = mid(tri[0], tri[1]), b = mid(tri[1], tri[2]), c = mid(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    f = std::move(next);
  }
  TriangleMesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) mesh.vertices.row(static_cast<Eigen::Index>(i)) = radius * v[i];
  mesh.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) mesh.faces.row(static_cast<Eigen::Index>(i)) = f[i];
  return mesh;
}

std::filesystem::path cgalMeshDir() { return CANOMAP_TEST_CGAL_MESHES; }
std::filesystem::path assimpModelDir() { return "/usr/share/assimp/models"; }
std::filesystem::path canomapExecutable() { return CANOMAP_TEST_EXECUTABLE; }

std::filesystem::path scratchDir(const std::string& name) {
  // ctest runs each test in its own process, in parallel: two tests that ask for the same name must
  // not remove each other's files, so the folder sits under the running test's own name.
  std::string test = "no-test";
  if (const auto* info = ::testing::UnitTest::GetInstance()->current_test_info()) {
    test = std::string(info->test_suite_name()) + "." + info->name();
    std::replace(test.begin(), test.end(), '/', '_');  // parameterized tests: Prefix/Suite.Name/0
  }
  const std::filesystem::path dir = std::filesystem::path(CANOMAP_TEST_SCRATCH) / test / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace canomap::test
