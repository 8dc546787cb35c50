#include "canomap/parts/parts.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/json_fields.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;

const PartDefinition* PartSet::find(const std::string& name) const {
  for (const PartDefinition& p : parts)
    if (p.name == name) return &p;
  return nullptr;
}

PartDefinition* PartSet::find(const std::string& name) {
  for (PartDefinition& p : parts)
    if (p.name == name) return &p;
  return nullptr;
}

void checkPartName(const std::string& name, const fs::path& source, const std::string& field) {
  if (name.empty() || name.size() > 64) throw InputError(source, field, "a part name has 1 to 64 characters, got " + std::to_string(name.size()));
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      throw InputError(source, field, "part name '" + name + "': only letters, digits, '_', '-' and '.' are allowed");
}

void checkPartColor(const std::string& c, const fs::path& source, const std::string& field) {
  if (c.empty()) return;
  if (c.size() != 7 || c[0] != '#' || !std::all_of(c.begin() + 1, c.end(), [](char x) { return std::isxdigit(static_cast<unsigned char>(x)); }))
    throw InputError(source, field, "expected a colour \"#rrggbb\", got \"" + c.substr(0, 40) + "\"");
}

namespace {

std::vector<int32_t> vertexIds(JsonFields& p, const std::string& key, int64_t vertex_count, size_t max_count, bool allow_empty) {
  const json& v = p.raw(key);
  if (!v.is_array()) p.fail(key, "expected an array of canonical vertex ids");
  if (v.empty() && !allow_empty) p.fail(key, "expected at least one canonical vertex id");
  if (v.size() > max_count) p.fail(key, std::to_string(v.size()) + " ids, at most " + std::to_string(max_count) + " are allowed");
  std::vector<int32_t> ids;
  ids.reserve(v.size());
  for (const json& id : v) {
    if (!id.is_number_integer()) p.fail(key, "expected integer vertex ids, found " + std::string(id.type_name()));
    const int64_t i = id.get<int64_t>();
    if (i < 0 || i >= vertex_count)
      p.fail(key, "vertex " + std::to_string(i) + " is outside the canonical mesh's " + std::to_string(vertex_count) + " vertices");
    ids.push_back(int32_t(i));
  }
  return ids;
}

}  // namespace

namespace {

// What turns parts given as points of the scan into canonical vertices.
struct ScanFrame {
  Eigen::Matrix4d scan_to_canonical;
  const Vertices* canonical;
  const BundleGeodesics* geodesics;
};

std::vector<int32_t> seedsFromPoints(JsonFields& p, const ScanFrame& scan) {
  const json& v = p.raw("seed_points");
  if (!v.is_array() || v.empty()) p.fail("seed_points", "expected an array of [x, y, z] points of the scan");
  if (v.size() > kMaxSeedsPerPart) p.fail("seed_points", std::to_string(v.size()) + " points, at most " + std::to_string(kMaxSeedsPerPart) + " are allowed");
  std::vector<int32_t> seeds;
  for (const json& q : v) {
    if (!q.is_array() || q.size() != 3 || !std::all_of(q.begin(), q.end(), [](const json& x) { return x.is_number() && std::isfinite(x.get<double>()); }))
      p.fail("seed_points", "expected points [x, y, z] of three finite numbers");
    const Eigen::Vector4d h = scan.scan_to_canonical * Eigen::Vector4d(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), 1.0);
    seeds.push_back(nearestVertex(*scan.canonical, h.head<3>()));
  }
  return seeds;
}

PartSet parseParts(const json& doc, const fs::path& source, int64_t vertex_count, bool require_vertices, const ScanFrame* scan) {
  JsonFields top(doc, source);
  top.integer("version", kPartsFormatVersion, kPartsFormatVersion, kPartsFormatVersion);
  PartSet set;
  set.object = top.string("object", "");
  const bool scan_frame = top.string("frame", "canonical", {"canonical", "scan"}) == "scan";
  if (scan_frame && !scan)
    top.fail("frame", "parts given as points of the scan (\"frame\": \"scan\") are resolved on an object bundle: give the bundle");
  if (top.has("parts") && !top.raw("parts").is_array()) top.fail("parts", "expected an array of parts");
  const std::vector<JsonFields> parts = top.objects("parts");
  if (parts.size() > kMaxParts) top.fail("parts", std::to_string(parts.size()) + " parts, at most " + std::to_string(kMaxParts) + " are allowed");
  std::set<std::string> names;
  for (JsonFields p : parts) {
    PartDefinition part;
    part.name = p.string("name");
    checkPartName(part.name, source, p.path("name"));
    if (!names.insert(part.name).second) p.fail("name", "a second part named '" + part.name + "'");
    part.seed_vertices = scan_frame ? seedsFromPoints(p, *scan) : vertexIds(p, "seed_vertices", vertex_count, kMaxSeedsPerPart, false);
    part.geodesic_radius_m = p.number("geodesic_radius_m");
    if (!(part.geodesic_radius_m >= 0) || !std::isfinite(part.geodesic_radius_m))
      p.fail("geodesic_radius_m", "expected a finite radius >= 0 metres");
    if (scan_frame) {
      part.vertices = geodesicBall(*scan->geodesics, part.seed_vertices, part.geodesic_radius_m);
    } else if (require_vertices || p.has("vertices")) {
      part.vertices = vertexIds(p, "vertices", vertex_count, size_t(vertex_count), !require_vertices);
      std::sort(part.vertices.begin(), part.vertices.end());
      part.vertices.erase(std::unique(part.vertices.begin(), part.vertices.end()), part.vertices.end());
    }
    part.color = p.string("color", "");
    checkPartColor(part.color, source, p.path("color"));
    p.finish();
    set.parts.push_back(std::move(part));
  }
  top.finish();
  return set;
}

}  // namespace

PartSet parsePartSet(const json& doc, const fs::path& source, int64_t vertex_count, bool require_vertices) {
  return parseParts(doc, source, vertex_count, require_vertices, nullptr);
}

PartSet readPartSet(const fs::path& file, int64_t vertex_count) { return parsePartSet(readJsonFile(file), file, vertex_count); }

PartSet readPartSet(const fs::path& file, const ObjectBundle& bundle) {
  const json doc = readJsonFile(file);
  // The object first: parts of another object would otherwise fail on a vertex id, misleadingly.
  if (doc.is_object() && doc.contains("object") && doc["object"].is_string() && doc["object"] != bundle.name())
    throw InputError(file, "object", "parts of '" + doc["object"].get<std::string>() + "', but the bundle " + bundle.dir().string() + " is '" + bundle.name() + "'");
  PartSet set;
  if (doc.is_object() && doc.value("frame", json()) == "scan") {
    const json& t = bundle.info().at("canonical_transform");
    ScanFrame scan;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) scan.scan_to_canonical(r, c) = t.at(r).at(c).get<double>();
    const TriangleMesh canonical = bundle.canonicalMesh();
    const auto geodesics = bundle.geodesics();
    scan.canonical = &canonical.vertices;
    scan.geodesics = geodesics.get();
    set = parseParts(doc, file, bundle.vertexCount(), true, &scan);
  } else {
    set = parsePartSet(doc, file, bundle.vertexCount());
  }
  if (set.object.empty()) set.object = bundle.name();
  return set;
}

PartSet readPartSetOrEmpty(const fs::path& file, const ObjectBundle& bundle) {
  if (!fs::exists(file)) return PartSet{bundle.name(), {}};
  return readPartSet(file, bundle);
}

json toJson(const PartSet& set) {
  json parts = json::array();
  for (const PartDefinition& p : set.parts) {
    json j = {{"name", p.name}, {"seed_vertices", p.seed_vertices}, {"geodesic_radius_m", p.geodesic_radius_m}, {"vertices", p.vertices}};
    if (!p.color.empty()) j["color"] = p.color;
    parts.push_back(std::move(j));
  }
  return {{"version", kPartsFormatVersion}, {"object", set.object}, {"parts", parts}};
}

void writePartSet(const fs::path& file, const PartSet& set) {
  const std::string text = toJson(set).dump(1) + "\n";
  if (fs::exists(file)) {
    // The backup is written atomically too, so that FILE.bak is always a whole previous version.
    writeFileAtomic(fs::path(file.string() + ".bak"), readFile(file), true);
  }
  writeFileAtomic(file, text, true);
}

std::vector<int32_t> geodesicBall(const BundleGeodesics& geodesics, const std::vector<int32_t>& seeds, double radius_m) {
  const int64_t n = geodesics.size();
  std::vector<float> nearest(size_t(n), std::numeric_limits<float>::infinity());
  std::vector<float> row(static_cast<size_t>(n));
  for (int32_t s : seeds) {
    if (s < 0 || s >= n) throw Error("geodesicBall: seed " + std::to_string(s) + " outside " + std::to_string(n) + " vertices");
    geodesics.row(s, row.data());
    for (int64_t v = 0; v < n; ++v) nearest[size_t(v)] = std::min(nearest[size_t(v)], row[size_t(v)]);
  }
  std::vector<int32_t> ball;
  for (int64_t v = 0; v < n; ++v)
    if (double(nearest[size_t(v)]) <= radius_m) ball.push_back(int32_t(v));
  for (int32_t s : seeds) ball.push_back(s);  // a seed is in its own part whatever its diagonal entry says
  std::sort(ball.begin(), ball.end());
  ball.erase(std::unique(ball.begin(), ball.end()), ball.end());
  return ball;
}

PartDefinition makePart(const std::string& name, std::vector<int32_t> seeds, double radius_m, const BundleGeodesics& geodesics,
                        std::string color) {
  PartDefinition p;
  p.name = name;
  p.geodesic_radius_m = radius_m;
  p.vertices = geodesicBall(geodesics, seeds, radius_m);
  p.seed_vertices = std::move(seeds);
  p.color = std::move(color);
  return p;
}

PartDefinition mirrorPart(const PartDefinition& part, const std::string& new_name, const std::vector<int32_t>& symmetry,
                          const BundleGeodesics& geodesics) {
  std::vector<int32_t> seeds;
  for (int32_t s : part.seed_vertices) {
    if (s < 0 || size_t(s) >= symmetry.size()) throw Error("mirrorPart: seed " + std::to_string(s) + " outside the symmetry map");
    seeds.push_back(symmetry[size_t(s)]);
  }
  return makePart(new_name, std::move(seeds), part.geodesic_radius_m, geodesics);
}

std::string mirroredName(const std::string& name) {
  static const std::vector<std::pair<std::string, std::string>> swaps = {
      {"left", "right"}, {"Left", "Right"}, {"LEFT", "RIGHT"}, {"_l", "_r"}, {"_L", "_R"}, {".l", ".r"}, {".L", ".R"}};
  for (const auto& [a, b] : swaps) {
    for (const auto& [from, to] : {std::pair{a, b}, std::pair{b, a}}) {
      // Words anywhere (left_hand); suffixes only at the end (hand_l, hand.L: Blender's convention).
      const bool suffix = from.size() == 2;
      if (suffix) {
        if (name.size() > from.size() && name.compare(name.size() - from.size(), from.size(), from) == 0)
          return name.substr(0, name.size() - from.size()) + to;
      } else if (const size_t at = name.find(from); at != std::string::npos) {
        return name.substr(0, at) + to + name.substr(at + from.size());
      }
    }
  }
  return name + "_mirror";
}

bool isGraspPoint(const PartDefinition& part, double diameter_m) {
  return part.seed_vertices.size() == 1 && part.geodesic_radius_m <= kGraspPointRadiusFraction * diameter_m;
}

int32_t nearestVertex(const Vertices& vertices, const Eigen::Vector3d& point) {
  if (vertices.rows() == 0) throw Error("nearestVertex: empty mesh");
  Eigen::Index best = 0;
  (vertices.rowwise() - point.transpose()).rowwise().squaredNorm().minCoeff(&best);
  return int32_t(best);
}

Eigen::Vector3f partColor(const PartDefinition& part, size_t index) {
  if (part.color.size() == 7) {
    const unsigned long rgb = std::stoul(part.color.substr(1), nullptr, 16);
    return {float((rgb >> 16) & 255) / 255.f, float((rgb >> 8) & 255) / 255.f, float(rgb & 255) / 255.f};
  }
  // matplotlib's tab10, the palette the web page uses too.
  static const uint32_t tab10[10] = {0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f, 0xbcbd22, 0x17becf};
  const uint32_t rgb = tab10[index % 10];
  return {float((rgb >> 16) & 255) / 255.f, float((rgb >> 8) & 255) / 255.f, float(rgb & 255) / 255.f};
}

}  // namespace canomap
