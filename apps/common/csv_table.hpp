#pragma once
// CSV for apps/: numeric tables read from files, text tables built from
// field lists, and files written atomically (one, or a set all or nothing).
//
// Reading: a UTF-8 byte-order mark at the start of the file is skipped (as
// TOML does); the first line that is neither blank nor a comment ('#' as its
// first non-blank character) is the header of column names; every further
// non-blank, non-comment line is a row of numbers separated by commas.
// Cells and names are trimmed of spaces/tabs (and a trailing '\r'); a name
// may be wrapped in double quotes. Every problem throws driveby::app::InputError
// with the file name, the 1-based line number and the column: unreadable
// file, empty file, duplicate or empty column name, ragged row (wrong number
// of cells), empty / non-numeric / non-finite cell, missing column (the
// message lists the available ones).
#include "apps/common/input_error.hpp"

#include <concepts>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace driveby::app {

class CsvTable {
 public:
  /// Reads a file; `path` is used in messages as given.
  static CsvTable read(const std::filesystem::path& path);
  /// Parses a stream; `source` names it in messages.
  static CsvTable parse(std::istream& in, const std::string& source);

  const std::string& source() const { return source_; }
  const std::vector<std::string>& names() const { return names_; }
  std::size_t rows() const { return lines_.size(); }
  bool has(std::string_view name) const;
  /// Column by name; throws InputError naming the file and listing the columns.
  const std::vector<double>& column(std::string_view name) const;
  /// 1-based line number in the file of data row r (0-based), for messages.
  std::size_t line_of_row(std::size_t r) const { return lines_.at(r); }

 private:
  std::string source_;
  std::vector<std::string> names_;
  std::vector<std::vector<double>> columns_;
  std::vector<std::size_t> lines_;
};

/// Shortest text that reads back to the same double (shortest_number,
/// kernels/common/format.hpp); NaN becomes an empty cell.
std::string format_number(double v);

/// Builds CSV text: a header row, then rows of numbers (NaN = empty cell).
class CsvWriter {
 public:
  explicit CsvWriter(std::vector<std::string> names);
  /// Appends one row; throws std::invalid_argument on a size mismatch.
  void add_row(std::span<const double> values);
  const std::string& text() const { return text_; }
  std::size_t columns() const { return n_; }

 private:
  std::size_t n_;
  std::string text_;
};

/// One cell of a text table: a number (NaN = empty cell, shortest round
/// trip), an integer or a flag (0/1), or text (double-quoted, quotes doubled,
/// when it holds a comma, a quote or a newline; a newline becomes a space).
struct CsvCell {
  std::string text;
  CsvCell(double v) : text(format_number(v)) {}
  template <std::integral T>
  CsvCell(T v) : text(std::to_string(v)) {}
  CsvCell(const std::string& s);
  CsvCell(const char* s) : CsvCell(std::string(s)) {}
};

/// A column of a table of `Row`s: its name and how a row gives its cell.
/// A table's field list names each column once, so header and rows agree.
template <class Row>
struct CsvField {
  const char* name;
  std::function<CsvCell(const Row&)> cell;
};

/// The header line of a field list.
template <class Row>
std::string csv_header(const std::vector<CsvField<Row>>& fields) {
  std::string t;
  for (std::size_t i = 0; i < fields.size(); ++i) (t += i ? "," : "") += fields[i].name;
  return t + "\n";
}

/// Appends one row of a field list to `text`.
template <class Row>
void csv_append(std::string& text, const std::vector<CsvField<Row>>& fields, const Row& row) {
  for (std::size_t i = 0; i < fields.size(); ++i) (text += i ? "," : "") += fields[i].cell(row).text;
  text += '\n';
}

/// Writes `text` to `path` through a temporary file in the same directory
/// and a rename, so a reader never sees a partial file under the final name.
/// Throws InputError (naming the path and the reason) if it cannot.
void write_text_atomically(const std::filesystem::path& path, std::string_view text);

/// Writes a set of files into `dir` all or nothing: every file goes first
/// into a temporary directory inside `dir`, then each is renamed into place
/// in the order given (put the file that marks the set complete last). If
/// anything fails, the files already moved are put back as they were (the
/// previous set, or none) and the temporaries removed; throws InputError
/// naming the file and the reason.
void write_files_atomically(const std::filesystem::path& dir,
                            const std::vector<std::pair<std::string, std::string>>& files);

}  // namespace driveby::app
