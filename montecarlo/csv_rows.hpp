#pragma once
// The CSV form of the result rows (results_schema.hpp), shared by samples.csv
// (samples_csv.cpp) and scenarios.csv / crossings.csv (results.cpp): the
// header of a column set, a row's cells out and in, the columns of a read
// header. Internal to montecarlo/; no file is opened here.
#include "kernels/common/csv_cells.hpp"
#include "montecarlo/result_files.hpp"
#include "montecarlo/results_schema.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <functional>
#include <limits>
#include <ostream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace driveby::montecarlo::csv_rows {

using cell::put;
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using csv::split;
using csv::strip_bom;
using csv::trim;

/// Where a cell sits, for messages.
struct CellPlace {
  const std::string& file;
  std::size_t line;
  const char* column;
  std::string prefix() const { return file + ":" + std::to_string(line) + ": column '" + column + "'"; }
};

template <class T>
void parse_integer(std::string_view s, T& v, const CellPlace& at) {
  if (s.empty()) throw ResultsError(at.prefix() + " is empty");
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size())
    throw ResultsError(at.prefix() + ": '" + std::string(s) + "' is not an integer of that column's range");
}

inline void parse(std::string_view s, cell::Count& v, const CellPlace& at) { parse_integer(s, v, at); }
inline void parse(std::string_view s, cell::Index& v, const CellPlace& at) { parse_integer(s, v, at); }
inline void parse(std::string_view s, cell::OptCount& v, const CellPlace& at) {
  if (s.empty()) {
    v.reset();
    return;
  }
  std::uint64_t x = 0;
  parse_integer(s, x, at);
  v = x;
}
inline void parse(std::string_view s, cell::Flag& v, const CellPlace& at) {
  if (s != "0" && s != "1") throw ResultsError(at.prefix() + ": '" + std::string(s) + "' is not 0 or 1");
  v = s == "1";
}
inline void parse(std::string_view s, cell::Real& v, const CellPlace& at) {
  if (s.empty()) {
    v = kNaN;
    return;
  }
  const char* first = s.data();
  if (*first == '+') ++first;
  const auto r = std::from_chars(first, s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size())
    throw ResultsError(at.prefix() + ": '" + std::string(s) + "' is not a number");
}
inline void parse(std::string_view s, cell::Text& v, const CellPlace&) { v.assign(s); }

inline constexpr std::size_t kAbsent = ~std::size_t{0};

/// Positions of a file's columns (the X-macro's order) in its header;
/// kAbsent for a missing optional column.
template <std::size_t N>
std::array<std::size_t, N> locate_columns(const std::vector<std::string_view>& header,
                                          const std::array<const char*, N>& names, const std::string& file) {
  std::array<std::size_t, N> at{};
  for (std::size_t k = 0; k < N; ++k) {
    const auto it = std::find(header.begin(), header.end(), std::string_view(names[k]));
    if (it == header.end() && may_be_absent(names[k])) {
      at[k] = kAbsent;
      continue;
    }
    if (it == header.end()) {
      std::string have;
      for (const auto& n : header) have += (have.empty() ? "" : ", ") + std::string(n);
      throw ResultsError(file + ": malformed: no column '" + names[k] + "' (columns: " + have +
                         "); not a driveby study's output?");
    }
    at[k] = static_cast<std::size_t>(it - header.begin());
  }
  return at;
}

template <std::size_t N>
std::string header_of(const std::array<const char*, N>& names, const Columns& columns = {}) {
  std::string h;
  for (std::size_t k = 0; k < N; ++k)
    if (written(names[k], columns)) h += (h.empty() ? "" : ",") + std::string(names[k]);
  return h + "\n";
}

template <class Row, std::size_t N>
void parse_row(const std::vector<std::string_view>& cells, const std::array<std::size_t, N>& at, Row& row,
               const std::string& file, std::size_t line) {
  std::size_t k = 0;
  for_each_cell(row, [&](const char* name, auto& cell) {
    const std::size_t c = at[k++];
    if (c != kAbsent) parse(cells[c], cell, CellPlace{file, line, name});
  });
}

template <class Row>
void put_row(std::string& out, const Row& row, const Columns& columns = {}) {
  bool first = true;
  for_each_cell(row, [&](const char* name, const auto& cell) {
    if (!written(name, columns)) return;
    if (!first) out += ',';
    first = false;
    put(out, cell);
  });
  out += '\n';
}

/// Writes `path` afresh with what `fill` writes (write_file_atomically).
inline void replace_file(const std::filesystem::path& path, const std::function<void(std::ostream&)>& fill) {
  std::ostringstream f;
  fill(f);
  write_file_atomically(path, f.view());
}

}  // namespace driveby::montecarlo::csv_rows
