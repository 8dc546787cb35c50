// Reading the formats scans come in, with files we did not write (assimp's test models and
// CGAL's meshes), and refusing broken ones with an InputError that names the file.
#include <gtest/gtest.h>

#include <fstream>

#include "canomap/core/error.hpp"
#include "canomap/core/mesh_io.hpp"
#include "test_meshes.hpp"

namespace canomap {
namespace {

namespace fs = std::filesystem;
const fs::path models = test::assimpModelDir();

TEST(LoadMesh, ObjWithMaterialsAndTexture) {
  const TriangleMesh m = loadMesh(models / "OBJ/spider.obj");
  EXPECT_GT(m.faceCount(), 1000);
  EXPECT_TRUE(m.hasUv());
  bool textured = false;
  for (const auto& mat : m.materials) textured |= mat.hasTexture() && fs::exists(mat.texture_file);
  EXPECT_TRUE(textured);
  EXPECT_EQ(m.face_material.size(), m.faceCount());
}

TEST(LoadMesh, ObjVertexColors) {
  const TriangleMesh m = loadMesh(models / "OBJ/cube_with_vertexcolors.obj");
  ASSERT_TRUE(m.hasColors());
  EXPECT_EQ(m.faceCount(), 12);
}

TEST(LoadMesh, PlyAsciiAndBinaryAgree) {
  const TriangleMesh a = loadMesh(models / "PLY/cube.ply");
  const TriangleMesh b = loadMesh(models / "PLY/cube_binary.ply");
  EXPECT_EQ(a.faceCount(), b.faceCount());
  EXPECT_NEAR(surfaceArea(a.vertices, a.faces), surfaceArea(b.vertices, b.faces), 1e-6);
}

TEST(LoadMesh, PlyVertexColoursAndUvs) {
  EXPECT_TRUE(loadMesh(models / "PLY/float-color.ply").hasColors());
  EXPECT_TRUE(loadMesh(models / "PLY/cube_uv.ply").hasUv());
}

TEST(LoadMesh, OffAndStl) {
  const TriangleMesh armadillo = loadMesh(test::cgalMeshDir() / "armadillo.off");
  EXPECT_EQ(armadillo.vertexCount(), 26002);
  EXPECT_EQ(armadillo.faceCount(), 52000);
  EXPECT_GT(loadMesh(models / "STL/Spider_binary.stl").faceCount(), 1000);
  EXPECT_GT(loadMesh(models / "STL/Spider_ascii.stl").faceCount(), 1000);
}

TEST(LoadMesh, GltfAndGlbWithEmbeddedTexture) {
  const TriangleMesh gltf = loadMesh(models / "glTF2/BoxTextured-glTF/BoxTextured.gltf");
  const TriangleMesh glb = loadMesh(models / "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb");
  for (const TriangleMesh* m : {&gltf, &glb}) {
    EXPECT_EQ(m->faceCount(), 12);
    EXPECT_TRUE(m->hasUv());
    ASSERT_FALSE(m->materials.empty());
    EXPECT_TRUE(m->materials[0].hasTexture());
    EXPECT_EQ(m->materials[0].texture_extension, ".png");
    // PNG magic: the bytes are the encoded image, copied as they are.
    ASSERT_GE(m->materials[0].texture_bytes.size(), 8u);
    EXPECT_EQ(m->materials[0].texture_bytes[1], 'P');
  }
  EXPECT_NEAR(surfaceArea(gltf.vertices, gltf.faces), surfaceArea(glb.vertices, glb.faces), 1e-9);
}

TEST(LoadMesh, ColladaDuckKeepsItsTexture) {
  const TriangleMesh duck = loadMesh(models / "Collada/duck.dae");
  ASSERT_FALSE(duck.materials.empty());
  EXPECT_TRUE(duck.materials[0].hasTexture());
  EXPECT_TRUE(duck.hasUv());
}

void expectInputError(const fs::path& file, const std::string& needle = "") {
  try {
    loadMesh(file);
    FAIL() << file << " was accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file.string()), std::string::npos) << what;
    if (!needle.empty()) {
      EXPECT_NE(what.find(needle), std::string::npos) << what;
    }
    EXPECT_EQ(what.find('\n'), std::string::npos) << "not one line: " << what;
  }
}

TEST(LoadMesh, BrokenGltfFilesAreInputErrors) {
  expectInputError(models / "glTF2/IndexOutOfRange/IndexOutOfRange.gltf", "out of range");
  expectInputError(models / "glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf", "out of range");
  expectInputError(models / "glTF2/wrongTypes/badArray.gltf", "meshes[0].primitives");
  expectInputError(models / "glTF2/wrongTypes/badNumber.gltf", "materials[0].normalTexture.scale");
  expectInputError(models / "glTF2/wrongTypes/badObject.gltf", "materials[0].pbrMetallicRoughness");
  expectInputError(models / "glTF2/wrongTypes/badString.gltf", "name");
  expectInputError(models / "glTF2/wrongTypes/badUint.gltf", "index");
  expectInputError(models / "glTF2/wrongTypes/badExtension.gltf", "extensions.KHR_texture_transform");
  expectInputError(models / "glTF2/MissingBin/BoxTextured.gltf");
}

TEST(LoadMesh, EmptyMissingAndFacelessFilesAreInputErrors) {
  const fs::path dir = test::scratchDir("mesh_io_bad");
  std::ofstream(dir / "empty.obj").close();
  expectInputError(dir / "empty.obj", "empty");
  expectInputError(dir / "missing.ply", "does not exist");
  expectInputError(models / "PLY/points.ply", "faces");
  expectInputError(models / "OBJ/testpoints.obj");
  std::ofstream(dir / "garbage.stl") << "this is not a mesh\n";
  expectInputError(dir / "garbage.stl");
}

TEST(Ply, WriteThenReadIsExact) {
  TriangleMesh m = test::icosphere(2, 0.3);
  m.uv = TexCoords::Random(m.vertexCount(), 2);
  m.colors = Colors::Constant(m.vertexCount(), 4, 0.5f);
  const fs::path file = test::scratchDir("ply") / "sphere.ply";
  writePly(file, m);
  const TriangleMesh back = readPly(file);
  EXPECT_EQ(back.faces, m.faces);
  EXPECT_LT((back.vertices - m.vertices).cwiseAbs().maxCoeff(), 1e-7);  // float32 on disk
  EXPECT_LT((back.uv - m.uv).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_NEAR(back.colors(0, 0), 128.f / 255.f, 1e-6);
  // assimp, an independent reader, sees the same mesh.
  const TriangleMesh viaAssimp = loadMesh(file);
  EXPECT_EQ(viaAssimp.faceCount(), m.faceCount());
  EXPECT_NEAR(surfaceArea(viaAssimp.vertices, viaAssimp.faces), surfaceArea(m.vertices, m.faces), 1e-5);
}

}  // namespace
}  // namespace canomap

#include "canomap/core/image.hpp"

namespace canomap {
namespace {

TEST(Png, WriteThenReadIsExact) {
  RgbImage image(7, 5, 0);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 7; ++x) image.at(x, y)[0] = static_cast<uint8_t>(10 * x + y), image.at(x, y)[2] = 200;
  const std::filesystem::path file = test::scratchDir("png") / "image.png";
  writePng(file, image);
  const RgbImage back = readPng(file);
  EXPECT_EQ(back.width, 7);
  EXPECT_EQ(back.height, 5);
  EXPECT_EQ(back.pixels, image.pixels);
  EXPECT_THROW(readPng(test::assimpModelDir() / "PLY/cube.ply"), InputError);
}

}  // namespace
}  // namespace canomap
