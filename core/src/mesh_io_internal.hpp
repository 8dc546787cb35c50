#pragma once
#include <filesystem>

#include "canomap/core/mesh.hpp"

namespace canomap::detail {
TriangleMesh loadWithAssimp(const std::filesystem::path& path);
TriangleMesh loadGltf(const std::filesystem::path& path);
// Throws InputError naming the JSON path of the first mistyped property.
void validateGltfSchema(const std::filesystem::path& path);
}  // namespace canomap::detail
