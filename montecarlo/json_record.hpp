#pragma once
// Typed JSON records read and written from one list of fields: a record type
// R takes part by a `visit_fields(R&, F&&)` template (for R and const R, in
// R's namespace, found by argument-dependent lookup) that calls
// `f("key", member)` for every member in the file's key order. The reader
// checks every field present for its type and names a wrong one by its full
// key ("runs[0].gates.test_kept"); a std::optional member may be absent, a
// plain one must be present (a std::vector one absent is empty); a record
// with a `json other` member keeps the keys it does not list. Used for
// study.json (study_json.cpp) and run.json (apps/simulate/run_json.cpp).
#include "kernels/common/problem.hpp"
#include "montecarlo/results_schema.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

namespace driveby::montecarlo::json_record {

using nlohmann::json;

template <class T>
struct is_vector : std::false_type {};
template <class T>
struct is_vector<std::vector<T>> : std::true_type {};

template <class T>
std::string want() {
  if constexpr (std::is_same_v<T, std::string>) return "a string";
  else if constexpr (std::is_same_v<T, std::uint64_t>) return "an integer >= 0";
  else if constexpr (std::is_same_v<T, std::int64_t>) return "an integer";
  else if constexpr (std::is_same_v<T, double>) return "a number";
  else if constexpr (std::is_same_v<T, bool>) return "true or false";
  else if constexpr (std::is_same_v<T, SamplesFormat>) return "\"csv\" or \"hdf5\"";
  else if constexpr (is_vector<T>::value) {
    using E = typename T::value_type;
    if constexpr (std::is_same_v<E, std::string>) return "an array of strings";
    else if constexpr (std::is_same_v<E, std::uint64_t> || std::is_same_v<E, std::int64_t>)
      return "an array of integers";
    else return "an array of objects";
  } else return "an object";
}

inline bool wrong(Problem* p, const std::string& key, const std::string& wanted, const json& v) {
  return fail(p, key, "must be " + wanted + " (got " + v.type_name() + ")");
}

template <class T>
bool read_value(const json& v, const std::string& key, T& out, Problem* p);

struct FieldReader {
  const json& object;
  std::string prefix;  ///< "runs[0]", "" at the top
  Problem* problem;
  bool ok = true;
  std::vector<std::string> known;

  std::string key(const char* name) const { return prefix.empty() ? std::string(name) : prefix + "." + name; }
  template <class T>
  void operator()(const char* name, std::optional<T>& member) {
    known.emplace_back(name);
    if (!ok) return;
    const auto it = object.find(name);
    if (it == object.end()) return;
    T v{};
    if (!(ok = read_value(*it, key(name), v, problem))) return;
    member = std::move(v);
  }
  template <class T>
  void operator()(const char* name, T& member) {
    known.emplace_back(name);
    if (!ok) return;
    const auto it = object.find(name);
    if (it == object.end()) {
      if constexpr (!is_vector<T>::value) ok = fail(problem, key(name), "is missing");
      return;  // an absent list is an empty one (runs)
    }
    ok = read_value(*it, key(name), member, problem);
  }
};

template <class T>
bool read_value(const json& v, const std::string& key, T& out, Problem* p) {
  if constexpr (std::is_same_v<T, json>) {
    out = v;
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (!v.is_string()) return wrong(p, key, want<T>(), v);
    out = v.get<std::string>();
  } else if constexpr (std::is_same_v<T, std::uint64_t>) {
    // A parsed file holds non-negative integers as unsigned; a document built in memory may not.
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
      return wrong(p, key, want<T>(), v);
    out = v.get<std::uint64_t>();
  } else if constexpr (std::is_same_v<T, std::int64_t>) {
    if (!v.is_number_integer() ||
        (v.is_number_unsigned() && v.get<std::uint64_t>() > std::uint64_t(std::numeric_limits<std::int64_t>::max())))
      return wrong(p, key, want<T>(), v);
    out = v.get<std::int64_t>();
  } else if constexpr (std::is_same_v<T, double>) {
    if (!v.is_number()) return wrong(p, key, want<T>(), v);
    out = v.get<double>();
  } else if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) return wrong(p, key, want<T>(), v);
    out = v.get<bool>();
  } else if constexpr (std::is_same_v<T, SamplesFormat>) {
    const std::optional<SamplesFormat> f = v.is_string() ? samples_format_named(v.get<std::string>()) : std::nullopt;
    if (!f) return fail(p, key, "must be \"csv\" or \"hdf5\" (got " + v.dump() + ")");
    out = *f;
  } else if constexpr (is_vector<T>::value) {
    if (!v.is_array()) return wrong(p, key, want<T>(), v);
    out.assign(v.size(), {});
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!read_value(v[i], key + "[" + std::to_string(i) + "]", out[i], p)) return false;
  } else {
    if (!v.is_object()) return wrong(p, key, want<T>(), v);
    FieldReader r{v, key, p, true, {}};
    visit_fields(out, r);
    if (!r.ok) return false;
    if constexpr (requires { out.other; }) {
      out.other = json::object();
      for (const auto& [k, x] : v.items())
        if (std::find(r.known.begin(), r.known.end(), k) == r.known.end()) out.other[k] = x;
    }
  }
  return true;
}

template <class T>
json write_value(const T& v);

struct FieldWriter {
  json& object;
  template <class T>
  void operator()(const char* name, const std::optional<T>& member) {
    if (member) object[name] = write_value(*member);
  }
  template <class T>
  void operator()(const char* name, const T& member) {
    object[name] = write_value(member);
  }
};

template <class T>
json write_value(const T& v) {
  if constexpr (std::is_same_v<T, SamplesFormat>) {
    return to_string(v);
  } else if constexpr (std::is_same_v<T, json> || std::is_arithmetic_v<T> || std::is_same_v<T, std::string>) {
    return json(v);
  } else if constexpr (is_vector<T>::value) {
    json a = json::array();
    for (const auto& x : v) a.push_back(write_value(x));
    return a;
  } else {
    json o = json::object();
    if constexpr (requires { v.other; }) o = v.other;
    FieldWriter w{o};
    visit_fields(v, w);
    return o;
  }
}


}  // namespace driveby::montecarlo::json_record
