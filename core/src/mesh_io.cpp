#include "canomap/core/mesh_io.hpp"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "mesh_io_internal.hpp"

namespace canomap {

namespace fs = std::filesystem;

TriangleMesh loadMesh(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "", "does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path, "", "is a folder, not a mesh file");
  if (fs::file_size(path, ec) == 0) throw InputError(path, "", "is empty");
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  TriangleMesh mesh = (ext == ".gltf" || ext == ".glb") ? detail::loadGltf(path) : detail::loadWithAssimp(path);
  if (!mesh.vertices.allFinite()) throw InputError(path, "vertices", "non-finite (NaN or infinite) vertex positions");
  return mesh;
}

void writeObj(const fs::path& obj, const TexturedScan& scan) {
  const fs::path mtl = fs::path(obj).replace_extension(".mtl"), jpg = fs::path(obj).replace_extension(".jpg");
  const Vertices normals = vertexNormals(scan.vertices, scan.faces);
  std::ostringstream o;
  o.precision(7);
  o << "# canomap\nmtllib " << mtl.filename().string() << "\n";
  for (int64_t i = 0; i < scan.vertices.rows(); ++i)
    o << "v " << scan.vertices(i, 0) << ' ' << scan.vertices(i, 1) << ' ' << scan.vertices(i, 2) << '\n';
  for (int64_t i = 0; i < normals.rows(); ++i) o << "vn " << normals(i, 0) << ' ' << normals(i, 1) << ' ' << normals(i, 2) << '\n';
  for (int64_t i = 0; i < scan.corner_uv.rows(); ++i) o << "vt " << scan.corner_uv(i, 0) << ' ' << scan.corner_uv(i, 1) << '\n';
  o << "usemtl surface\n";
  for (int64_t f = 0; f < scan.faces.rows(); ++f) {
    o << 'f';
    for (int k = 0; k < 3; ++k) o << ' ' << scan.faces(f, k) + 1 << '/' << 3 * f + k + 1 << '/' << scan.faces(f, k) + 1;
    o << '\n';
  }
  writeFileAtomic(jpg, scan.texture_jpeg);
  writeFileAtomic(mtl, "newmtl surface\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 10\nillum 1\nmap_Kd " + jpg.filename().string() + "\n");
  writeFileAtomic(obj, o.str());
}

Vertices vertexNormals(const Vertices& v, const Faces& f) {
  Vertices n = Vertices::Zero(v.rows(), 3);
  for (int64_t i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)), b = v.row(f(i, 1)), c = v.row(f(i, 2));
    const Eigen::Vector3d area_normal = (b - a).cross(c - a);  // length = 2 * area
    for (int k = 0; k < 3; ++k) n.row(f(i, k)) += area_normal.transpose();
  }
  for (int64_t i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    if (len > 0) n.row(i) /= len;
  }
  return n;
}

namespace {
template <typename T>
void put(std::string& out, T value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof value);
}
}  // namespace

void writePly(const fs::path& path, const TriangleMesh& mesh, bool with_normals) {
  const bool multi_material = mesh.materials.size() > 1 && mesh.face_material.size() == mesh.faceCount();
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\ncomment written by canomap\n";
  h << "element vertex " << mesh.vertexCount() << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (with_normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.hasUv()) h << "property float s\nproperty float t\n";
  if (mesh.hasColors()) h << "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n";
  h << "element face " << mesh.faceCount() << "\nproperty list uchar int vertex_indices\n";
  if (multi_material) h << "property int material\n";
  h << "end_header\n";
  std::string out = h.str();
  const Vertices normals = with_normals ? vertexNormals(mesh.vertices, mesh.faces) : Vertices();
  out.reserve(out.size() + mesh.vertexCount() * 36 + mesh.faceCount() * 17);
  auto byte = [](float x) { return static_cast<uint8_t>(std::clamp(std::lround(x * 255.f), 0L, 255L)); };
  for (int64_t i = 0; i < mesh.vertexCount(); ++i) {
    for (int c = 0; c < 3; ++c) put(out, static_cast<float>(mesh.vertices(i, c)));
    if (with_normals) for (int c = 0; c < 3; ++c) put(out, static_cast<float>(normals(i, c)));
    if (mesh.hasUv()) for (int c = 0; c < 2; ++c) put(out, mesh.uv(i, c));
    if (mesh.hasColors()) for (int c = 0; c < 4; ++c) put(out, byte(mesh.colors(i, c)));
  }
  for (int64_t i = 0; i < mesh.faceCount(); ++i) {
    put(out, uint8_t{3});
    for (int c = 0; c < 3; ++c) put(out, mesh.faces(i, c));
    if (multi_material) put(out, static_cast<int32_t>(mesh.face_material[i]));
  }
  writeFileAtomic(path, out);
}

namespace {

struct PlyProperty {
  std::string name, type, count_type;  // count_type non-empty for lists
};
struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

int typeSize(const fs::path& path, const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  throw InputError(path, "header", "unknown PLY type '" + t + "'");
}

double readBinary(const char*& p, const char* end, const std::string& t, const fs::path& path) {
  const int size = typeSize(path, t);
  if (p + size > end) throw InputError(path, "", "truncated PLY data");
  double v = 0;
  auto get = [&](auto x) {
    std::memcpy(&x, p, sizeof x);
    v = static_cast<double>(x);
  };
  if (t == "char" || t == "int8") get(int8_t{});
  else if (t == "uchar" || t == "uint8") get(uint8_t{});
  else if (t == "short" || t == "int16") get(int16_t{});
  else if (t == "ushort" || t == "uint16") get(uint16_t{});
  else if (t == "int" || t == "int32") get(int32_t{});
  else if (t == "uint" || t == "uint32") get(uint32_t{});
  else if (t == "float" || t == "float32") get(float{});
  else get(double{});
  p += size;
  return v;
}

}  // namespace

TriangleMesh readPly(const fs::path& path) {
  const std::string bytes = readFile(path);
  const size_t header_end = bytes.find("end_header\n");
  if (bytes.rfind("ply", 0) != 0 || header_end == std::string::npos) throw InputError(path, "", "not a PLY file");
  std::istringstream header(bytes.substr(0, header_end));
  std::string line, format;
  std::vector<PlyElement> elements;
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") ls >> format;
    else if (key == "element") {
      elements.emplace_back();
      ls >> elements.back().name >> elements.back().count;
    } else if (key == "property") {
      if (elements.empty()) throw InputError(path, "header", "property before element");
      PlyProperty p;
      ls >> p.type;
      if (p.type == "list") ls >> p.count_type >> p.type;
      ls >> p.name;
      elements.back().properties.push_back(p);
    }
  }
  if (format != "binary_little_endian" && format != "ascii") throw InputError(path, "format", "unsupported PLY format '" + format + "'");
  const bool ascii = format == "ascii";
  const char* p = bytes.data() + header_end + 11;
  const char* end = bytes.data() + bytes.size();
  std::istringstream text(ascii ? std::string(p, end) : std::string());
  auto value = [&](const std::string& type) -> double {
    if (!ascii) return readBinary(p, end, type, path);
    double v;
    if (!(text >> v)) throw InputError(path, "", "truncated PLY data");
    return v;
  };

  TriangleMesh mesh;
  for (const auto& el : elements) {
    auto has = [&](const char* n) { return std::any_of(el.properties.begin(), el.properties.end(), [&](auto& q) { return q.name == n; }); };
    if (el.name == "vertex") {
      mesh.vertices.resize(el.count, 3);
      if (has("s") || has("u") || has("texture_u")) mesh.uv.resize(el.count, 2);
      if (has("red")) mesh.colors.setOnes(el.count, 4);
    }
    if (el.name == "face") {
      mesh.faces.resize(el.count, 3);
      if (has("material")) mesh.face_material.resize(el.count);
    }
    for (int64_t i = 0; i < el.count; ++i) {
      for (const auto& prop : el.properties) {
        if (!prop.count_type.empty()) {
          const auto n = static_cast<int64_t>(value(prop.count_type));
          std::vector<int64_t> idx(n);
          for (auto& x : idx) x = static_cast<int64_t>(value(prop.type));
          if (el.name == "face" && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
            if (n != 3) throw InputError(path, "face", "only triangles are supported by this reader");
            for (int c = 0; c < 3; ++c) mesh.faces(i, c) = static_cast<int32_t>(idx[c]);
          }
          continue;
        }
        const double v = value(prop.type);
        if (el.name == "vertex") {
          const bool byte_color = prop.type == "uchar" || prop.type == "uint8";
          if (prop.name == "x") mesh.vertices(i, 0) = v;
          else if (prop.name == "y") mesh.vertices(i, 1) = v;
          else if (prop.name == "z") mesh.vertices(i, 2) = v;
          else if (prop.name == "s" || prop.name == "u" || prop.name == "texture_u") mesh.uv(i, 0) = static_cast<float>(v);
          else if (prop.name == "t" || prop.name == "v" || prop.name == "texture_v") mesh.uv(i, 1) = static_cast<float>(v);
          else if (prop.name == "red") mesh.colors(i, 0) = static_cast<float>(byte_color ? v / 255 : v);
          else if (prop.name == "green") mesh.colors(i, 1) = static_cast<float>(byte_color ? v / 255 : v);
          else if (prop.name == "blue") mesh.colors(i, 2) = static_cast<float>(byte_color ? v / 255 : v);
          else if (prop.name == "alpha") mesh.colors(i, 3) = static_cast<float>(byte_color ? v / 255 : v);
        } else if (el.name == "face" && prop.name == "material") {
          mesh.face_material[i] = static_cast<int>(v);
        }
      }
    }
  }
  for (int64_t i = 0; i < mesh.faceCount(); ++i)
    for (int c = 0; c < 3; ++c)
      if (mesh.faces(i, c) < 0 || mesh.faces(i, c) >= mesh.vertexCount()) throw InputError(path, "face", "vertex index out of range");
  return mesh;
}

}  // namespace canomap
