#pragma once
// Strict TOML reading for driveby's configuration files.
//
// A TableReader reads one table: every key it is asked for is type-checked
// and recorded, with its default when absent, into the resolved JSON
// configuration (written out as run.json / study.json), and finish() refuses
// keys nobody asked for. Every error is an InputError naming the file, the
// dotted key, the line and what is allowed.
#include "apps/common/input_error.hpp"
#include "kernels/common/problem.hpp"

#include <nlohmann/json.hpp>
#include <toml.hpp>

#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace driveby::app {

class TableReader {
 public:
  /// `table` may be null (an absent section: every key takes its default).
  TableReader(const toml::value* table, std::string path, std::string file, nlohmann::json& resolved);

  /// A real number (integers accepted) within [lo, hi] (inclusive ends unless
  /// the open_* flags say otherwise).
  double number(const std::string& key, double fallback, double lo, double hi, bool open_lo = false,
                bool open_hi = false);
  long integer(const std::string& key, long fallback, long lo, long hi);
  std::string choice(const std::string& key, const std::string& fallback, const std::vector<std::string>& allowed);
  std::string string(const std::string& key, const std::string& fallback);
  std::vector<long> integers(const std::string& key, const std::vector<long>& fallback, std::size_t count, long lo,
                             long hi);
  /// A 64-bit stream id (absent: 0): an integer in [0, 2^63 - 1], or, since a
  /// TOML integer stops at 2^63 - 1, a string of decimal digits up to
  /// 2^64 - 1 (the baseline's sample id, as crossings.csv writes it).
  std::uint64_t id64(const std::string& key);
  bool has(const std::string& key) const;
  /// The raw value of `key` (null when absent), marked as read, for a
  /// caller that reads it itself; its resolved entry is resolved_entry(key).
  const toml::value* raw(const std::string& key);
  nlohmann::json& resolved_entry(const std::string& key) { return (*resolved_)[key]; }
  /// Array of tables ([[path.key]]); each element gets its own reader.
  std::vector<TableReader> tables(const std::string& key);

  /// Refuses keys that were not read.
  void finish() const;
  /// What finish()'s "known keys here" lists beyond the keys read: `add`, the
  /// keys a caller took from the table before this reader saw it; minus
  /// `remove`, keys read here that this file may not set.
  void hint(const std::vector<std::string>& add, const std::vector<std::string>& remove = {});

  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  /// fail() for an options struct's Problem, its key relative to this table.
  [[noreturn]] void fail(const Problem& problem) const { fail(problem.key, problem.what); }
  const std::string& file() const { return file_; }
  std::string dotted(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

 private:
  const toml::value* find(const std::string& key) const;

  const toml::value* table_;
  std::string path_, file_;
  nlohmann::json* resolved_;
  std::set<std::string> read_, hint_add_, hint_remove_;
};

/// Parses a TOML file; unreadable or malformed files become InputError, and
/// so do files beyond the bounds below, checked before the parser sees them
/// (docs/limits.md): toml11 copies a key's whole line into every value it
/// parses on that line, so the parse time grows with the square of a line's
/// length.
inline constexpr std::uintmax_t kMaxConfigBytes = 1 << 20;
inline constexpr std::size_t kMaxConfigLineBytes = 4096;
/// toml11 parses nested arrays and inline tables by recursion, so ~6,000
/// levels overflow the stack; a configuration needs 3 or 4.
inline constexpr std::size_t kMaxConfigNesting = 32;
/// Throws InputError naming `file` and the line where the brackets and braces
/// of `text` (outside strings and comments) nest deeper than kMaxConfigNesting.
void check_nesting(const std::string& text, const std::string& file);
toml::value parse_toml_file(const std::filesystem::path& path);
/// The checks and parse of parse_toml_file on text already read; `file`
/// names it in messages.
toml::value parse_toml_text(std::string text, const std::string& file);

/// The value at a dotted key ("bridge.damage[2].length", indices from 1) of
/// `root`, or null.
const toml::value* find_dotted(const toml::value& root, const std::string& dotted);

/// "FILE: key 'KEY' (line N): WHY", the line where `root` sets KEY.
[[noreturn]] void fail_at_key(const toml::value& root, const std::string& file, const std::string& key,
                              const std::string& why);
/// The same for a Problem whose key is a dotted key of `root`.
[[noreturn]] void fail_at_key(const toml::value& root, const std::string& file, const Problem& problem);

/// Whether `v` was parsed from text (a file): a document built in memory
/// (the Python module's dict configurations) has no lines to point at.
bool from_source(const toml::value& v);
/// " (line N)" for a value parsed from a file, else empty.
std::string line_note(const toml::value& v);

/// A key as an error message shows it: at most 64 characters.
std::string shown_key(const std::string& key);

/// Reader of one top-level section, refusing unknown top-level sections.
class DocumentReader {
 public:
  DocumentReader(const toml::value& root, std::string file, const std::vector<std::string>& sections);
  TableReader section(const std::string& name, nlohmann::json& resolved) const;

 private:
  const toml::value& root_;
  std::string file_;
};

}  // namespace driveby::app
