// Reading scans (OBJ/MTL, PLY, OFF, STL, glTF/GLB and whatever assimp reads) and writing PLY.
#pragma once

#include <filesystem>
#include <string>

#include "canomap/core/mesh.hpp"

namespace canomap {

// Reads a triangle mesh with its UVs, vertex colours and materials. Node transforms are baked in,
// polygons are triangulated, points and lines are dropped. Throws InputError naming the file for
// a missing, empty, unreadable or inconsistent file, or one without any triangle.
TriangleMesh loadMesh(const std::filesystem::path& path);

// Binary little-endian PLY: x y z [nx ny nz] [s t] [red green blue alpha], faces as int lists,
// plus a per-face `material` int when the mesh has several materials. Written atomically.
void writePly(const std::filesystem::path& path, const TriangleMesh& mesh, bool with_normals = true);

// Reads the binary or ASCII PLY files writePly makes (and most simple PLY files) exactly,
// without reordering vertices. Throws InputError on anything else.
TriangleMesh readPly(const std::filesystem::path& path);

// A textured scan the way phone scanning apps hand one over: positions shared by the faces, one
// texture coordinate per face corner (row 3f+k is face f's corner k; v up, as in OBJ and after
// glTF's flip), one material whose base colour is the encoded JPEG `texture_jpeg`.
struct TexturedScan {
  Vertices vertices;
  Faces faces;
  TexCoords corner_uv;
  std::string texture_jpeg;
};

// OBJ (v, vn smooth normals, vt per corner) + STEM.mtl + STEM.jpg next to it, each written atomically.
void writeObj(const std::filesystem::path& obj, const TexturedScan& scan);
// Binary glTF 2.0: vertices split per corner (glTF has one index per vertex), normals, the JPEG
// embedded in the binary chunk, a rough non-metallic material. Written atomically.
void writeGlb(const std::filesystem::path& glb, const TexturedScan& scan);

// Area-weighted vertex normals (unit length; zero for isolated vertices).
Vertices vertexNormals(const Vertices& v, const Faces& f);

}  // namespace canomap
