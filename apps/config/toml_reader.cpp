#include "apps/config/toml_reader.hpp"

#include "kernels/common/format.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>

namespace driveby::app {

namespace {

/// The TOML library's message without its own function names ("[error]
/// toml::insert_value: table ... already exists" -> "table ... already
/// exists"): the user wrote a file, not a call.
std::string without_parser_names(std::string m) {
  if (m.rfind("[error] ", 0) == 0) m.erase(0, 8);
  while (m.rfind("toml::", 0) == 0) {
    const std::size_t colon = m.find(": ");
    if (colon == std::string::npos || m.find_first_of(" \n") < colon) break;
    m.erase(0, colon + 2);
  }
  return m;
}

}  // namespace

namespace {

std::string type_name(const toml::value& v) {
  std::ostringstream s;
  s << v.type();
  return s.str();
}

std::string line_suffix(const toml::value* v) { return v ? line_note(*v) : std::string(); }

/// toml11 3.7 reads a decimal integer with `istream >> int64`, which saturates
/// instead of failing: 99999999999999999999 arrives as 9223372036854775807.
/// A saturated value is real only if its source text says so.
bool saturated(const toml::value& v) {
  if (!from_source(v)) return false;
  const auto x = v.as_integer();
  if (x != std::numeric_limits<toml::integer>::max() && x != std::numeric_limits<toml::integer>::min()) return false;
  const auto loc = v.location();
  if (loc.column() < 1 || loc.line_str().size() < loc.column() - 1) return true;
  std::string digits;
  for (char c : loc.line_str().substr(loc.column() - 1, loc.region()))
    if (c != '_' && c != '+') digits += c;
  return digits != std::to_string(x);
}

}  // namespace

bool from_source(const toml::value& v) {
  // toml11 gives a value built in memory a bare region whose line is "?".
  return toml::detail::get_region(v)->line_num() != "?";
}

std::string line_note(const toml::value& v) {
  return from_source(v) ? " (line " + std::to_string(v.location().line()) + ")" : std::string();
}

TableReader::TableReader(const toml::value* table, std::string path, std::string file, nlohmann::json& resolved)
    : table_(table), path_(std::move(path)), file_(std::move(file)), resolved_(&resolved) {
  if (table_ && !table_->is_table()) throw InputError(file_ + ": '" + path_ + "' must be a table");
}

void TableReader::fail(const std::string& key, const std::string& what) const {
  throw InputError(file_ + ": key '" + shown_key(dotted(key)) + "'" + line_suffix(find(key)) + ": " + what);
}

const toml::value* TableReader::find(const std::string& key) const {
  if (!table_) return nullptr;
  const auto& t = table_->as_table();
  const auto it = t.find(key);
  return it == t.end() ? nullptr : &it->second;
}

bool TableReader::has(const std::string& key) const { return find(key) != nullptr; }

const toml::value* TableReader::raw(const std::string& key) {
  read_.insert(key);
  return find(key);
}

double TableReader::number(const std::string& key, double fallback, double lo, double hi, bool open_lo,
                           bool open_hi) {
  read_.insert(key);
  double x = fallback;
  if (const toml::value* v = find(key)) {
    if (v->is_floating()) x = v->as_floating();
    else if (v->is_integer()) x = static_cast<double>(v->as_integer());
    else fail(key, "must be a number (got " + type_name(*v) + ")");
  }
  const bool ok = std::isfinite(x) && (open_lo ? x > lo : x >= lo) && (open_hi ? x < hi : x <= hi);
  if (!ok) {
    const std::string range = std::string(open_lo ? "(" : "[") + readable_number(lo) + ", " + readable_number(hi) + (open_hi ? ")" : "]");
    fail(key, "must be in " + range + " (got " + readable_number(x) + ")");
  }
  (*resolved_)[key] = x;
  return x;
}

long TableReader::integer(const std::string& key, long fallback, long lo, long hi) {
  read_.insert(key);
  long x = fallback;
  if (const toml::value* v = find(key)) {
    if (!v->is_integer()) fail(key, "must be an integer (got " + type_name(*v) + ")");
    if (saturated(*v))
      fail(key, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                    "] (got a number beyond the 64-bit integer range)");
    x = static_cast<long>(v->as_integer());
  }
  if (x < lo || x > hi)
    fail(key, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " +
                  std::to_string(x) + ")");
  (*resolved_)[key] = x;
  return x;
}

std::uint64_t TableReader::id64(const std::string& key) {
  read_.insert(key);
  std::uint64_t x = 0;
  const std::string allowed =
      "must be an integer in [0, 9223372036854775807] or a string of digits up to \"18446744073709551615\" "
      "(2^64 - 1, the baseline's id)";
  if (const toml::value* v = find(key)) {
    if (v->is_integer()) {
      if (saturated(*v) || v->as_integer() < 0)
        fail(key, allowed + " (got " + (saturated(*v) ? std::string("a number beyond the 64-bit integer range")
                                                      : std::to_string(v->as_integer())) + ")");
      x = static_cast<std::uint64_t>(v->as_integer());
    } else if (v->is_string()) {
      const std::string& t = v->as_string();
      const auto r = std::from_chars(t.data(), t.data() + t.size(), x);
      if (t.empty() || t[0] == '-' || t[0] == '+' || r.ec != std::errc() || r.ptr != t.data() + t.size())
        fail(key, allowed + " (got \"" + t + "\")");
    } else {
      fail(key, allowed + " (got " + type_name(*v) + ")");
    }
  }
  (*resolved_)[key] = x;
  return x;
}

std::string TableReader::string(const std::string& key, const std::string& fallback) {
  read_.insert(key);
  std::string s = fallback;
  if (const toml::value* v = find(key)) {
    if (!v->is_string()) fail(key, "must be a string (got " + type_name(*v) + ")");
    s = v->as_string().str;
  }
  (*resolved_)[key] = s;
  return s;
}

std::string TableReader::choice(const std::string& key, const std::string& fallback,
                                const std::vector<std::string>& allowed) {
  const std::string s = string(key, fallback);
  for (const auto& a : allowed)
    if (a == s) return s;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + ("'" + a + "'");
  fail(key, "must be one of " + list + " (got '" + s + "')");
}

std::vector<long> TableReader::integers(const std::string& key, const std::vector<long>& fallback, std::size_t count,
                                        long lo, long hi) {
  read_.insert(key);
  std::vector<long> out = fallback;
  if (const toml::value* v = find(key)) {
    if (!v->is_array()) fail(key, "must be an array of " + std::to_string(count) + " integers");
    out.clear();
    for (const auto& e : v->as_array()) {
      if (!e.is_integer()) fail(key, "must be an array of integers");
      out.push_back(static_cast<long>(e.as_integer()));
    }
  }
  if (out.size() != count) fail(key, "must hold exactly " + std::to_string(count) + " integers");
  for (long x : out)
    if (x < lo || x > hi)
      fail(key, "entries must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " +
                    std::to_string(x) + ")");
  (*resolved_)[key] = out;
  return out;
}

std::vector<TableReader> TableReader::tables(const std::string& key) {
  read_.insert(key);
  std::vector<TableReader> out;
  (*resolved_)[key] = nlohmann::json::array();
  const toml::value* v = find(key);
  if (!v) return out;
  if (!v->is_array()) fail(key, "must be an array of tables ([[" + dotted(key) + "]])");
  auto& arr = (*resolved_)[key];
  const auto& a = v->as_array();
  for (std::size_t i = 0; i < a.size(); ++i) arr.push_back(nlohmann::json::object());
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_table()) fail(key, "must be an array of tables ([[" + dotted(key) + "]])");
    out.emplace_back(&a[i], dotted(key) + "[" + std::to_string(i + 1) + "]", file_, arr[i]);
  }
  return out;
}

void TableReader::finish() const {
  if (!table_) return;
  for (const auto& [k, v] : table_->as_table())
    if (!read_.count(k)) {
      std::set<std::string> shown = hint_add_;
      for (const auto& r : read_)
        if (!hint_remove_.count(r)) shown.insert(r);
      std::string known;
      for (const auto& r : shown) known += (known.empty() ? "" : ", ") + r;
      throw InputError(file_ + ": unknown key '" + shown_key(dotted(k)) + "'" + line_note(v) +
                       "; known keys here: " + known);
    }
}

void TableReader::hint(const std::vector<std::string>& add, const std::vector<std::string>& remove) {
  hint_add_.insert(add.begin(), add.end());
  hint_remove_.insert(remove.begin(), remove.end());
}

toml::value parse_toml_file(const std::filesystem::path& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (fs::exists(status) && !fs::is_regular_file(status))
    throw InputError(path.string() + ": not a regular file (a configuration file is a TOML text file)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open the file for reading");
  const auto size = fs::file_size(path, ec);
  if (!ec && size > kMaxConfigBytes)
    throw InputError(path.string() + ": the file holds " + std::to_string(size) + " bytes; a configuration file may hold " +
                     "at most " + std::to_string(kMaxConfigBytes) + " (see docs/limits.md)");
  return parse_toml_text((std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>())), path.string());
}

toml::value parse_toml_text(std::string text, const std::string& file) {
  const std::filesystem::path path(file);
  if (text.size() > kMaxConfigBytes)
    throw InputError(path.string() + ": the file holds more than " + std::to_string(kMaxConfigBytes) +
                     " bytes, the most a configuration file may hold (see docs/limits.md)");
  std::size_t line = 1, start = 0;
  for (std::size_t i = 0; i <= text.size(); ++i) {
    if (i < text.size() && text[i] != '\n') continue;
    if (i - start > kMaxConfigLineBytes)
      throw InputError(path.string() + ": line " + std::to_string(line) + " holds " + std::to_string(i - start) +
                       " characters; a line may hold at most " + std::to_string(kMaxConfigLineBytes) +
                       " (write long arrays one entry per line; see docs/limits.md)");
    ++line;
    start = i + 1;
  }
  check_nesting(text, path.string());
  try {
    std::istringstream is(std::move(text));
    return toml::parse(is, path.string());
  } catch (const toml::exception& e) {
    throw InputError(path.string() + ": malformed TOML: " + without_parser_names(e.what()));
  } catch (const std::exception& e) {
    throw InputError(path.string() + ": cannot read: " + e.what());
  }
}

void check_nesting(const std::string& text, const std::string& file) {
  // A lexer just deep enough to skip strings and comments, so that a '[' in
  // a name or a comment does not count; malformed text is toml11's to refuse.
  std::size_t depth = 0, line = 1, i = 0;
  const std::size_t n = text.size();
  const auto starts = [&](const char* s) { return text.compare(i, std::char_traits<char>::length(s), s) == 0; };
  const auto skip_to_line_end = [&] {
    while (i < n && text[i] != '\n') ++i;
  };
  while (i < n) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      ++i;
    } else if (c == '#') {
      skip_to_line_end();
    } else if (starts("\"\"\"") || starts("'''")) {
      const std::string close = text.substr(i, 3);
      const bool escapes = c == '"';
      for (i += 3; i < n && !starts(close.c_str()); ++i) {
        if (text[i] == '\n') ++line;
        if (escapes && text[i] == '\\' && i + 1 < n) {
          if (text[i + 1] == '\n') ++line;
          ++i;
        }
      }
      i += 3;
    } else if (c == '"' || c == '\'') {
      for (++i; i < n && text[i] != c && text[i] != '\n'; ++i)
        if (c == '"' && text[i] == '\\' && i + 1 < n && text[i + 1] != '\n') ++i;
      if (i < n && text[i] == c) ++i;
    } else {
      if (c == '[' || c == '{') {
        if (++depth > kMaxConfigNesting)
          throw InputError(file + ": line " + std::to_string(line) + ": arrays and inline tables nest deeper than " +
                           std::to_string(kMaxConfigNesting) + " levels, the most a configuration file may nest " +
                           "(see docs/limits.md)");
      } else if ((c == ']' || c == '}') && depth > 0) {
        --depth;
      }
      ++i;
    }
  }
}

const toml::value* find_dotted(const toml::value& root, const std::string& dotted) {
  const toml::value* v = &root;
  std::size_t pos = 0;
  while (pos < dotted.size() && v) {
    const std::size_t end = dotted.find_first_of(".[", pos);
    const std::string name = dotted.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    if (!name.empty()) {
      if (!v->is_table()) return nullptr;
      const auto& t = v->as_table();
      const auto it = t.find(name);
      if (it == t.end()) return nullptr;
      v = &it->second;
    }
    if (end == std::string::npos) break;
    pos = end + 1;
    if (dotted[end] == '[') {
      const std::size_t close = dotted.find(']', pos);
      if (close == std::string::npos || !v->is_array()) return nullptr;
      const std::size_t i = std::stoul(dotted.substr(pos, close - pos));
      if (i < 1 || i > v->as_array().size()) return nullptr;
      v = &v->as_array()[i - 1];
      pos = close + 1;
      if (pos < dotted.size() && dotted[pos] == '.') ++pos;
    }
  }
  return v == &root ? nullptr : v;
}

void fail_at_key(const toml::value& root, const std::string& file, const std::string& key, const std::string& why) {
  throw InputError(file + ": key '" + shown_key(key) + "'" + line_suffix(find_dotted(root, key)) + ": " + why);
}

void fail_at_key(const toml::value& root, const std::string& file, const Problem& problem) {
  fail_at_key(root, file, problem.key, problem.what);
}

std::string shown_key(const std::string& key) {
  constexpr std::size_t kShown = 64;
  return key.size() <= kShown ? key : key.substr(0, kShown) + "... (" + std::to_string(key.size()) + " characters)";
}

DocumentReader::DocumentReader(const toml::value& root, std::string file, const std::vector<std::string>& sections)
    : root_(root), file_(std::move(file)) {
  if (!root_.is_table()) throw InputError(file_ + ": the document must be a table");
  for (const auto& [k, v] : root_.as_table()) {
    bool known = false;
    for (const auto& s : sections) known = known || s == k;
    if (!known) {
      std::string list;
      for (const auto& s : sections) list += (list.empty() ? "[" : ", [") + s + "]";
      throw InputError(file_ + ": unknown section or key '" + shown_key(k) + "'" + line_note(v) +
                       "; sections are " + list);
    }
    if (!v.is_table()) throw InputError(file_ + ": '" + k + "' must be a table ([" + k + "])");
  }
}

TableReader DocumentReader::section(const std::string& name, nlohmann::json& resolved) const {
  const auto& t = root_.as_table();
  const auto it = t.find(name);
  resolved[name] = nlohmann::json::object();
  return TableReader(it == t.end() ? nullptr : &it->second, name, file_, resolved[name]);
}

}  // namespace driveby::app
