#include "montecarlo/samples_csv.hpp"

#include "montecarlo/csv_rows.hpp"
#include "montecarlo/result_files.hpp"

#include <fstream>

namespace driveby::montecarlo {

using namespace csv_rows;

std::string samples_header() { return header_of(kSampleColumns, Columns{false}); }
std::string samples_header(const Study& study) { return header_of(kSampleColumns, StudyColumns(study).columns); }

void append_row(std::string& out, const SampleRow& row, bool assessment_columns, bool damage_columns) {
  put_row(out, row, Columns{assessment_columns, damage_columns});
}

void append_sample_rows(std::string& out, const Study& study, const SampleResult& r) {
  const StudyColumns with(study);
  for_each_sample_row(study, r, [&](const SampleRow& row) { put_row(out, row, with.columns); });
}

SamplesReadSummary read_samples_csv(const std::filesystem::path& path, const SamplesLayout& layout,
                                    const std::function<void(const SampleView&)>& on_sample,
                                    const SamplesReadOptions& options) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ResultsError(file + ": cannot be read");
  SamplesReadSummary sum;
  {
    std::error_code ec;
    sum.file_bytes = std::filesystem::file_size(path, ec);
  }
  std::string line;
  std::vector<std::string_view> cells;
  std::vector<std::string> header_names;
  std::array<std::size_t, kSampleColumns.size()> at{};
  std::size_t header_cells = 0;
  bool have_header = false;
  std::size_t line_no = 0;
  std::uintmax_t offset = 0;  // of the next line
  SampleBlocks blocks(layout, file, on_sample, options);

  auto take = [&](std::string_view text, std::uintmax_t end_byte) {
    split(text, cells);
    if (!have_header) {
      header_names.assign(cells.begin(), cells.end());
      const std::vector<std::string_view> names(header_names.begin(), header_names.end());
      at = locate_columns(names, kSampleColumns, file);
      for (std::size_t k = 0; k < kSampleColumns.size(); ++k)
        if (at[k] == kAbsent && std::find(layout.scores.begin(), layout.scores.end(), kSampleColumns[k]) !=
                                    layout.scores.end())
          throw ResultsError(file + ": malformed: no column '" + kSampleColumns[k] +
                             "' although study.json lists that score");
      header_cells = names.size();
      have_header = true;
      sum.valid_bytes = end_byte;
      return;
    }
    if (cells.size() != header_cells)
      throw ResultsError(blocks.where(line_no) + "malformed row: " + std::to_string(cells.size()) +
                         " cells, the header has " + std::to_string(header_cells));
    SampleRow r;
    parse_row(cells, at, r, file, line_no);
    blocks.take(std::move(r), line_no, end_byte);
  };

  while (std::getline(in, line)) {
    ++line_no;
    if (in.eof()) {  // a last line without '\n': cut mid-write
      sum.partial_line = !line.empty();
      break;
    }
    offset += line.size() + 1;
    if (line_no == 1) strip_bom(line);
    if (trim(line).empty()) continue;
    const bool last = in.peek() == std::char_traits<char>::eof();
    if (options.drop_bad_last_line && last) {
      try {
        take(line, offset);
      } catch (const ResultsError&) {
        sum.dropped_last_line = true;
      }
    } else {
      take(line, offset);
    }
  }
  if (in.bad()) throw ResultsError(file + ": read error");
  if (!have_header) throw ResultsError(file + ": empty file (no header)");
  sum.samples = blocks.samples();
  if (blocks.samples() > 0) sum.valid_bytes = blocks.valid_end();
  sum.incomplete_last_sample = blocks.incomplete();
  return sum;
}

bool check_csv_for_resume(const std::filesystem::path& path, const Study& study, ResumeScan& scan) {
  const std::string header = samples_header(study);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ResultsError(path.string() + ": cannot open for reading");
  std::string head(header.size(), '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  if (head != header) {
    if (head.size() < header.size() && header.compare(0, head.size(), head) == 0) {
      std::error_code ec;
      scan.file_bytes = std::filesystem::file_size(path, ec);
      return false;  // cut in the header
    }
    throw ResultsError(path.string() + ": the header is not that of a driveby study's samples.csv");
  }
  return true;
}

namespace {

/// samples.csv: one write(2) per commit straight to the file, so a crash
/// loses only unwritten commits and at worst leaves a partial row (which a
/// resume drops).
class CsvSamplesWriter final : public SamplesWriter {
 public:
  CsvSamplesWriter(const std::filesystem::path& path, const Study& study, const ResumeScan& scan)
      : file_(prepared(path, study, scan)), study_(study) {}
  void append(std::span<const SampleResult> samples) override {
    buffer_.clear();
    for (const auto& r : samples) append_sample_rows(buffer_, study_, r);
    file_.write(buffer_);
  }
  void close() override { file_.close(); }

 private:
  /// The file cut back to the scanned prefix, or a fresh one with its header.
  static const std::filesystem::path& prepared(const std::filesystem::path& path, const Study& study,
                                               const ResumeScan& scan) {
    if (scan.valid_bytes > 0) {
      if (scan.valid_bytes != scan.file_bytes) std::filesystem::resize_file(path, scan.valid_bytes);
    } else {
      replace_file(path, [&](std::ostream& f) { f << samples_header(study); });
    }
    return path;
  }

  AppendedFile file_;
  const Study& study_;
  std::string buffer_;
};

}  // namespace

std::unique_ptr<SamplesWriter> open_csv_writer(const std::filesystem::path& path, const Study& study,
                                               const ResumeScan& scan) {
  return std::make_unique<CsvSamplesWriter>(path, study, scan);
}

}  // namespace driveby::montecarlo
