#include "canomap/core/json_fields.hpp"

#include <cmath>
#include <sstream>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"

namespace canomap {

using nlohmann::json;

json readJsonFile(const std::filesystem::path& file) {
  const std::string text = readFile(file);
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // e.byte is the offset of the error: turn it into a line number.
    const size_t at = std::min<size_t>(e.byte, text.size());
    const long line = 1 + std::count(text.begin(), text.begin() + long(at), '\n');
    throw InputError(file, "", "not valid JSON (line " + std::to_string(line) + "): " + e.what());
  }
}

namespace {
const json& emptyObject() {
  static const json e = json::object();
  return e;
}
std::string typeName(const json& j) { return j.type_name(); }
}  // namespace

JsonFields::JsonFields(json object, std::filesystem::path file, std::string prefix)
    : root_(std::make_shared<const json>(std::move(object))), j_(root_->is_null() ? emptyObject() : *root_), file_(std::move(file)),
      prefix_(std::move(prefix)) {
  if (!j_.is_object()) throw InputError(file_, prefix_.empty() ? "(top level)" : prefix_, "expected an object, found " + typeName(j_));
}

JsonFields::JsonFields(std::shared_ptr<const json> root, const json* node, std::filesystem::path file, std::string prefix)
    : root_(std::move(root)), j_(node->is_null() ? emptyObject() : *node), file_(std::move(file)), prefix_(std::move(prefix)) {
  if (!j_.is_object()) throw InputError(file_, prefix_, "expected an object, found " + typeName(j_));
}

void JsonFields::fail(const std::string& key, const std::string& what) const { throw InputError(file_, path(key), what); }

bool JsonFields::has(const std::string& key) const { return j_.contains(key); }

const json* JsonFields::find(const std::string& key) {
  used_.insert(key);
  auto it = j_.find(key);
  return it == j_.end() ? nullptr : &*it;
}

const json& JsonFields::raw(const std::string& key) {
  const json* v = find(key);
  if (!v) fail(key, "missing");
  return *v;
}

double JsonFields::number(const std::string& key) {
  const json& v = raw(key);
  if (!v.is_number()) fail(key, "expected a number, found " + typeName(v));
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(key, "not finite");
  return d;
}

double JsonFields::number(const std::string& key, double fallback, std::optional<double> min, std::optional<double> max) {
  const double d = has(key) ? number(key) : (used_.insert(key), fallback);
  if ((min && d < *min) || (max && d > *max)) {
    std::ostringstream s;
    s << d << " is out of range [" << (min ? std::to_string(*min) : "-inf") << ", " << (max ? std::to_string(*max) : "inf") << "]";
    fail(key, s.str());
  }
  return d;
}

int64_t JsonFields::integer(const std::string& key) {
  const json& v = raw(key);
  if (!v.is_number_integer()) fail(key, "expected an integer, found " + (v.is_number() ? std::string("a fraction") : typeName(v)));
  return v.get<int64_t>();
}

int64_t JsonFields::integer(const std::string& key, int64_t fallback, std::optional<int64_t> min, std::optional<int64_t> max) {
  const int64_t d = has(key) ? integer(key) : (used_.insert(key), fallback);
  if ((min && d < *min) || (max && d > *max))
    fail(key, std::to_string(d) + " is out of range [" + (min ? std::to_string(*min) : "-inf") + ", " + (max ? std::to_string(*max) : "inf") + "]");
  return d;
}

bool JsonFields::boolean(const std::string& key, bool fallback) {
  const json* v = find(key);
  if (!v) return fallback;
  if (!v->is_boolean()) fail(key, "expected true or false, found " + typeName(*v));
  return v->get<bool>();
}

std::string JsonFields::string(const std::string& key) {
  const json& v = raw(key);
  if (!v.is_string()) fail(key, "expected a string, found " + typeName(v));
  return v.get<std::string>();
}

std::string JsonFields::string(const std::string& key, const std::string& fallback, const std::vector<std::string>& allowed) {
  const std::string s = has(key) ? string(key) : (used_.insert(key), fallback);
  if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    fail(key, "\"" + s + "\" is not one of " + list);
  }
  return s;
}

std::vector<double> JsonFields::numbers(const std::string& key, size_t count) {
  const json& v = raw(key);
  if (!v.is_array() || v.size() != count) fail(key, "expected an array of " + std::to_string(count) + " numbers");
  std::vector<double> out;
  for (const json& e : v) {
    if (!e.is_number()) fail(key, "expected an array of " + std::to_string(count) + " numbers, found a " + typeName(e));
    out.push_back(e.get<double>());
    if (!std::isfinite(out.back())) fail(key, "not finite");
  }
  return out;
}

std::vector<double> JsonFields::numbers(const std::string& key, size_t count, const std::vector<double>& fallback) {
  if (!has(key)) return used_.insert(key), fallback;
  return numbers(key, count);
}

std::vector<std::string> JsonFields::strings(const std::string& key, const std::vector<std::string>& fallback) {
  const json* v = find(key);
  if (!v) return fallback;
  if (!v->is_array()) fail(key, "expected an array of strings, found " + typeName(*v));
  std::vector<std::string> out;
  for (const json& e : *v) {
    if (!e.is_string()) fail(key, "expected an array of strings, found a " + typeName(e));
    out.push_back(e.get<std::string>());
  }
  return out;
}

std::pair<double, double> JsonFields::range(const std::string& key, std::pair<double, double> fallback, double lo, double hi) {
  std::pair<double, double> r = fallback;
  if (has(key)) {
    const auto v = numbers(key, 2);
    r = {v[0], v[1]};
  } else {
    used_.insert(key);
  }
  if (r.first > r.second) fail(key, "min " + std::to_string(r.first) + " is above max " + std::to_string(r.second));
  if (r.first < lo || r.second > hi)
    fail(key, "[" + std::to_string(r.first) + ", " + std::to_string(r.second) + "] is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return r;
}

JsonFields JsonFields::object(const std::string& key) {
  const json* v = find(key);
  if (v && !v->is_object()) fail(key, "expected an object, found " + typeName(*v));
  return JsonFields(root_, v ? v : &emptyObject(), file_, path(key));
}

std::vector<JsonFields> JsonFields::objects(const std::string& key) {
  const json* v = find(key);
  std::vector<JsonFields> out;
  if (!v) return out;
  if (!v->is_array()) fail(key, "expected an array, found " + typeName(*v));
  for (size_t i = 0; i < v->size(); ++i) out.push_back(JsonFields(root_, &(*v)[i], file_, path(key) + "[" + std::to_string(i) + "]"));
  return out;
}

void JsonFields::finish() const {
  for (auto it = j_.begin(); it != j_.end(); ++it)
    if (!used_.count(it.key())) fail(it.key(), "unknown key");
}

}  // namespace canomap
