// Strict type checks for the glTF 2.0 properties we read (and their siblings). tinygltf
// silently skips mistyped optional properties; a user's broken export should be an error that
// names the property instead (assimp's glTF2/wrongTypes test models are such files).
#include <algorithm>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "mesh_io_internal.hpp"

namespace canomap::detail {

namespace {

using json = nlohmann::json;
enum class Type { String, UInt, Number, Bool, Object, NumberArray, UIntArray, StringArray, ObjectArray, Any };
struct Schema;
struct Field {
  Type type;
  const Schema* child = nullptr;  // for Object and ObjectArray
};
struct Schema {
  std::map<std::string, Field> fields;
};

const Schema kTextureInfo{{{"index", {Type::UInt}}, {"texCoord", {Type::UInt}}, {"scale", {Type::Number}}, {"strength", {Type::Number}}}};
const Schema kPbr{{{"baseColorFactor", {Type::NumberArray}}, {"baseColorTexture", {Type::Object, &kTextureInfo}},
                   {"metallicFactor", {Type::Number}}, {"roughnessFactor", {Type::Number}},
                   {"metallicRoughnessTexture", {Type::Object, &kTextureInfo}}}};
const Schema kMaterial{{{"name", {Type::String}}, {"pbrMetallicRoughness", {Type::Object, &kPbr}},
                        {"normalTexture", {Type::Object, &kTextureInfo}}, {"occlusionTexture", {Type::Object, &kTextureInfo}},
                        {"emissiveTexture", {Type::Object, &kTextureInfo}}, {"emissiveFactor", {Type::NumberArray}},
                        {"alphaMode", {Type::String}}, {"alphaCutoff", {Type::Number}}, {"doubleSided", {Type::Bool}}}};
const Schema kAttributes{};  // values checked below: all UInt
const Schema kPrimitive{{{"attributes", {Type::Object, &kAttributes}}, {"indices", {Type::UInt}}, {"material", {Type::UInt}},
                         {"mode", {Type::UInt}}, {"targets", {Type::Any}}}};
const Schema kMesh{{{"name", {Type::String}}, {"primitives", {Type::ObjectArray, &kPrimitive}}, {"weights", {Type::NumberArray}}}};
const Schema kNode{{{"name", {Type::String}}, {"mesh", {Type::UInt}}, {"children", {Type::UIntArray}}, {"matrix", {Type::NumberArray}},
                    {"translation", {Type::NumberArray}}, {"rotation", {Type::NumberArray}}, {"scale", {Type::NumberArray}},
                    {"camera", {Type::UInt}}, {"skin", {Type::UInt}}, {"weights", {Type::NumberArray}}}};
const Schema kAccessor{{{"name", {Type::String}}, {"bufferView", {Type::UInt}}, {"byteOffset", {Type::UInt}}, {"componentType", {Type::UInt}},
                        {"normalized", {Type::Bool}}, {"count", {Type::UInt}}, {"type", {Type::String}}, {"max", {Type::NumberArray}},
                        {"min", {Type::NumberArray}}, {"sparse", {Type::Any}}}};
const Schema kBufferView{{{"name", {Type::String}}, {"buffer", {Type::UInt}}, {"byteOffset", {Type::UInt}}, {"byteLength", {Type::UInt}},
                          {"byteStride", {Type::UInt}}, {"target", {Type::UInt}}}};
const Schema kBuffer{{{"name", {Type::String}}, {"uri", {Type::String}}, {"byteLength", {Type::UInt}}}};
const Schema kImage{{{"name", {Type::String}}, {"uri", {Type::String}}, {"mimeType", {Type::String}}, {"bufferView", {Type::UInt}}}};
const Schema kTexture{{{"name", {Type::String}}, {"sampler", {Type::UInt}}, {"source", {Type::UInt}}}};
const Schema kSampler{{{"name", {Type::String}}, {"magFilter", {Type::UInt}}, {"minFilter", {Type::UInt}}, {"wrapS", {Type::UInt}}, {"wrapT", {Type::UInt}}}};
const Schema kScene{{{"name", {Type::String}}, {"nodes", {Type::UIntArray}}}};
const Schema kAsset{{{"version", {Type::String}}, {"generator", {Type::String}}, {"copyright", {Type::String}}, {"minVersion", {Type::String}}}};
const Schema kRoot{{{"asset", {Type::Object, &kAsset}}, {"scene", {Type::UInt}}, {"scenes", {Type::ObjectArray, &kScene}},
                    {"nodes", {Type::ObjectArray, &kNode}}, {"meshes", {Type::ObjectArray, &kMesh}},
                    {"accessors", {Type::ObjectArray, &kAccessor}}, {"bufferViews", {Type::ObjectArray, &kBufferView}},
                    {"buffers", {Type::ObjectArray, &kBuffer}}, {"materials", {Type::ObjectArray, &kMaterial}},
                    {"images", {Type::ObjectArray, &kImage}}, {"textures", {Type::ObjectArray, &kTexture}},
                    {"samplers", {Type::ObjectArray, &kSampler}}, {"extensionsUsed", {Type::StringArray}},
                    {"extensionsRequired", {Type::StringArray}}, {"animations", {Type::Any}}, {"cameras", {Type::Any}},
                    {"skins", {Type::Any}}}};

const char* describe(Type t) {
  switch (t) {
    case Type::String: return "a string";
    case Type::UInt: return "a non-negative integer";
    case Type::Number: return "a number";
    case Type::Bool: return "a boolean";
    case Type::Object: return "an object";
    case Type::NumberArray: return "an array of numbers";
    case Type::UIntArray: return "an array of non-negative integers";
    case Type::StringArray: return "an array of strings";
    case Type::ObjectArray: return "an array of objects";
    case Type::Any: return "anything";
  }
  return "";
}

bool isUInt(const json& v) { return v.is_number_unsigned() || (v.is_number_integer() && v.get<int64_t>() >= 0); }

bool matches(const json& v, Type t) {
  auto all = [&](auto pred) { return v.is_array() && std::all_of(v.begin(), v.end(), pred); };
  switch (t) {
    case Type::String: return v.is_string();
    case Type::UInt: return isUInt(v);
    case Type::Number: return v.is_number();
    case Type::Bool: return v.is_boolean();
    case Type::Object: return v.is_object();
    case Type::NumberArray: return all([](const json& x) { return x.is_number(); });
    case Type::UIntArray: return all(isUInt);
    case Type::StringArray: return all([](const json& x) { return x.is_string(); });
    case Type::ObjectArray: return all([](const json& x) { return x.is_object(); });
    case Type::Any: return true;
  }
  return false;
}

void check(const json& object, const Schema& schema, const std::string& where, const std::filesystem::path& file) {
  for (const auto& [key, value] : object.items()) {
    const std::string here = where.empty() ? key : where + "." + key;
    if (key == "extras") continue;
    if (key == "extensions") {
      if (!value.is_object()) throw InputError(file, here, "expected an object");
      for (const auto& [name, ext] : value.items())
        if (!ext.is_object()) throw InputError(file, here + "." + name, "expected an object");
      continue;
    }
    if (&schema == &kAttributes) {
      if (!isUInt(value)) throw InputError(file, here, "expected an accessor index");
      continue;
    }
    const auto it = schema.fields.find(key);
    if (it == schema.fields.end()) continue;  // unknown properties are allowed by the glTF schema
    const Field& field = it->second;
    if (!matches(value, field.type)) throw InputError(file, here, std::string("expected ") + describe(field.type));
    if (field.type == Type::Object && field.child) check(value, *field.child, here, file);
    if (field.type == Type::ObjectArray && field.child)
      for (size_t i = 0; i < value.size(); ++i) check(value[i], *field.child, here + "[" + std::to_string(i) + "]", file);
  }
}

}  // namespace

void validateGltfSchema(const std::filesystem::path& path) {
  const std::string bytes = readFile(path);
  std::string text = bytes;
  if (bytes.size() >= 20 && std::memcmp(bytes.data(), "glTF", 4) == 0) {  // GLB: the first chunk is the JSON
    uint32_t chunk_length = 0, chunk_type = 0;
    std::memcpy(&chunk_length, bytes.data() + 12, 4);
    std::memcpy(&chunk_type, bytes.data() + 16, 4);
    if (chunk_type != 0x4E4F534Au || 20ull + chunk_length > bytes.size()) throw InputError(path, "", "invalid GLB: no JSON chunk");
    text = bytes.substr(20, chunk_length);
  }
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(path, "", std::string("invalid glTF JSON: ") + e.what());
  }
  if (!root.is_object()) throw InputError(path, "", "invalid glTF: the top level is not an object");
  check(root, kRoot, "", path);
}

}  // namespace canomap::detail
