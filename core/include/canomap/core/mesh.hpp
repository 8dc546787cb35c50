// The one mesh type every stage shares: Eigen matrices, row-major, metres once prepared.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace canomap {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Faces = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
using TexCoords = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;
using Colors = Eigen::Matrix<float, Eigen::Dynamic, 4, Eigen::RowMajor>;  // RGBA in [0, 1]

struct Material {
  std::string name;
  Eigen::Vector4f base_color{1.f, 1.f, 1.f, 1.f};
  // Base-colour texture: either a file on disk or encoded image bytes (glTF/GLB embed them).
  std::filesystem::path texture_file;
  std::vector<uint8_t> texture_bytes;
  std::string texture_extension;  // ".png", ".jpg", ... (of the file or of the bytes)
  bool hasTexture() const { return !texture_file.empty() || !texture_bytes.empty(); }
};

struct TriangleMesh {
  Vertices vertices;
  Faces faces;
  TexCoords uv;              // empty, or one row per vertex
  Colors colors;             // empty, or one row per vertex
  Eigen::VectorXi face_material;  // empty, or one entry per face (index into materials)
  std::vector<Material> materials;

  int64_t vertexCount() const { return vertices.rows(); }
  int64_t faceCount() const { return faces.rows(); }
  bool hasUv() const { return uv.rows() > 0; }
  bool hasColors() const { return colors.rows() > 0; }
};

// Keeps only the listed vertices (in order) and remaps faces; faces touching a dropped vertex
// must have been removed by the caller. `new_index[old]` is -1 for dropped vertices.
void keepVertices(TriangleMesh& mesh, const std::vector<int32_t>& new_index, int64_t kept_count);
// Keeps the faces whose flag is true (and their material ids).
void keepFaces(TriangleMesh& mesh, const std::vector<bool>& keep);

// Surface area (sum of triangle areas).
double surfaceArea(const Vertices& v, const Faces& f);
// Largest distance between two vertices (exact, via the convex hull).
double vertexDiameter(const Vertices& v);
// Farthest-point sampling: `first`, then repeatedly the point farthest from those taken (ties to
// the lowest index); min(count, rows) indices, deterministic.
std::vector<Eigen::Index> farthestPoints(const Vertices& points, int count, Eigen::Index first = 0);

}  // namespace canomap
