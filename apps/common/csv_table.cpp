#include "apps/common/csv_table.hpp"

#include "kernels/common/csv_cells.hpp"
#include "kernels/common/format.hpp"
#include "montecarlo/result_files.hpp"  // write_file_atomically, ResultsError

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <unistd.h>

namespace driveby::app {

namespace {

using csv::trim;

bool skip_line(std::string_view line) {
  const auto t = trim(line);
  return t.empty() || t.front() == '#';
}

/// The column names of a header line: unquoted, none empty, none twice.
std::vector<std::string> header_names(const std::vector<std::string_view>& cells, const std::string& source,
                                      std::size_t lineno) {
  std::vector<std::string> names;
  for (std::size_t c = 0; c < cells.size(); ++c) {
    std::string_view name = cells[c];
    if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
    if (name.empty())
      throw InputError(source + ": line " + std::to_string(lineno) + ": header column " + std::to_string(c + 1) +
                       " has no name");
    for (const auto& prev : names)
      if (prev == name)
        throw InputError(source + ": line " + std::to_string(lineno) + ": column name '" + std::string(name) +
                         "' appears twice in the header");
    names.emplace_back(name);
  }
  return names;
}

/// One data cell as a finite double; `where` (file, line, column) leads the message.
double number_cell(std::string_view cell, const std::string& where) {
  if (cell.empty()) throw InputError(where + "empty cell");
  double v = 0.0;
  const char* first = cell.data();
  if (*first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [ptr, ec] = std::from_chars(first, cell.data() + cell.size(), v);
  if (ec == std::errc::result_out_of_range)
    throw InputError(where + "number '" + std::string(cell) + "' is out of the double range");
  if (ec != std::errc() || ptr != cell.data() + cell.size())
    throw InputError(where + "not a number: '" + std::string(cell) + "'");
  if (!std::isfinite(v)) throw InputError(where + "non-finite value '" + std::string(cell) + "'");
  return v;
}

/// Writes each file into the fresh directory `tmp`; messages name it under `dir`.
void stage_files(const std::filesystem::path& dir, const std::filesystem::path& tmp,
                 const std::vector<std::pair<std::string, std::string>>& files) {
  // Through the one file writer (O_EXCL | O_NOFOLLOW temporary, errno named),
  // though `tmp` is this process's own fresh directory.
  for (const auto& [name, text] : files) {
    try {
      montecarlo::write_file_atomically(tmp / name, text);
    } catch (const montecarlo::ResultsError& e) {
      throw InputError((dir / name).string() + ": cannot write output file; nothing was replaced (" + e.what() + ")");
    }
  }
}

/// Moves the previous file of each name aside into `old`, then the staged
/// one in from `tmp`; undoes both on the first failure so `dir` holds one
/// whole set.
void move_into_place(const std::filesystem::path& dir, const std::filesystem::path& tmp,
                     const std::filesystem::path& old, const std::vector<std::pair<std::string, std::string>>& files) {
  namespace fs = std::filesystem;
  std::error_code ec;
  std::vector<std::string> moved_aside, moved_in;
  try {
    for (const auto& [name, text] : files) {
      const fs::path dest = dir / name;
      const auto st = fs::symlink_status(dest, ec);
      if (fs::exists(st)) {
        if (!fs::is_regular_file(st))
          throw InputError(dest.string() + ": cannot be replaced: it is not a regular file (a directory?); nothing "
                                           "was replaced");
        fs::rename(dest, old / name, ec);
        if (ec) throw InputError(dest.string() + ": cannot move the previous file aside: " + ec.message());
        moved_aside.push_back(name);
      }
      fs::rename(tmp / name, dest, ec);
      if (ec) throw InputError(dest.string() + ": cannot move the new file into place: " + ec.message());
      moved_in.push_back(name);
    }
  } catch (...) {
    std::error_code e;
    for (const auto& n : moved_in) fs::remove(dir / n, e);
    for (const auto& n : moved_aside) fs::rename(old / n, dir / n, e);
    throw;
  }
}

}  // namespace

CsvTable CsvTable::read(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code ec;
    const bool exists = std::filesystem::exists(path, ec);
    throw InputError(path.string() + ": cannot open file" + (exists ? " (permission denied?)" : " (no such file)"));
  }
  return parse(in, path.string());
}

CsvTable CsvTable::parse(std::istream& in, const std::string& source) {
  CsvTable t;
  t.source_ = source;
  std::string line;
  std::vector<std::string_view> cells;
  std::size_t lineno = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++lineno;
    // A UTF-8 byte-order mark (spreadsheet exports) is not part of the first name.
    if (lineno == 1) csv::strip_bom(line);
    if (skip_line(line)) continue;
    csv::split(line, cells);
    if (!have_header) {
      t.names_ = header_names(cells, source, lineno);
      t.columns_.resize(t.names_.size());
      have_header = true;
      continue;
    }
    if (cells.size() != t.names_.size())
      throw InputError(source + ": line " + std::to_string(lineno) + ": ragged row: " + std::to_string(cells.size()) +
                       " cells, but the header has " + std::to_string(t.names_.size()) + " columns");
    for (std::size_t c = 0; c < cells.size(); ++c)
      t.columns_[c].push_back(
          number_cell(cells[c], source + ": line " + std::to_string(lineno) + ", column '" + t.names_[c] + "': "));
    t.lines_.push_back(lineno);
  }
  if (in.bad()) throw InputError(source + ": read error");
  if (!have_header) throw InputError(source + ": no header row (the file is empty or all comments)");
  return t;
}

bool CsvTable::has(std::string_view name) const {
  for (const auto& n : names_)
    if (n == name) return true;
  return false;
}

const std::vector<double>& CsvTable::column(std::string_view name) const {
  for (std::size_t c = 0; c < names_.size(); ++c)
    if (names_[c] == name) return columns_[c];
  std::string avail;
  for (const auto& n : names_) avail += (avail.empty() ? "" : ", ") + n;
  throw InputError(source_ + ": no column '" + std::string(name) + "' (available: " + avail + ")");
}

std::string format_number(double v) { return std::isnan(v) ? std::string() : shortest_number(v); }

CsvCell::CsvCell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) {
    text = s;
    return;
  }
  text = "\"";
  for (char c : s) {
    if (c == '"') text += '"';
    text += c == '\n' ? ' ' : c;
  }
  text += '"';
}

CsvWriter::CsvWriter(std::vector<std::string> names) : n_(names.size()) {
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (c) text_ += ',';
    text_ += names[c];
  }
  text_ += '\n';
}

void CsvWriter::add_row(std::span<const double> values) {
  if (values.size() != n_)
    throw std::invalid_argument("CsvWriter: row of " + std::to_string(values.size()) + " values for " +
                                std::to_string(n_) + " columns");
  for (std::size_t c = 0; c < values.size(); ++c) {
    if (c) text_ += ',';
    text_ += format_number(values[c]);
  }
  text_ += '\n';
}

void write_text_atomically(const std::filesystem::path& path, std::string_view text) {
  try {
    montecarlo::write_file_atomically(path, text);
  } catch (const montecarlo::ResultsError& e) {
    throw InputError(e.what());
  }
}

void write_files_atomically(const std::filesystem::path& dir,
                            const std::vector<std::pair<std::string, std::string>>& files) {
  namespace fs = std::filesystem;
  const std::string tag = std::to_string(::getpid());
  const fs::path tmp = dir / (".driveby-new." + tag), old = dir / (".driveby-old." + tag);
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::remove_all(old, ec);
  auto clean_up = [&] {
    std::error_code e;
    fs::remove_all(tmp, e);
    fs::remove_all(old, e);
  };
  try {
    if (!fs::create_directory(tmp, ec) || !fs::create_directory(old, ec))
      throw InputError(dir.string() + ": cannot create a temporary directory there: " + ec.message());
    stage_files(dir, tmp, files);
    move_into_place(dir, tmp, old, files);
  } catch (...) {
    clean_up();
    throw;
  }
  clean_up();
}

}  // namespace driveby::app
