#include "montecarlo/results.hpp"

#include "kernels/common/csv_cells.hpp"
#include "kernels/common/format.hpp"
#include "montecarlo/results_hdf5.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <concepts>
#include <type_traits>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>
#include <fstream>
#include <sstream>
#include <string_view>

namespace driveby::montecarlo {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------- cells out
void put(std::string& out, double v) {
  if (std::isnan(v)) return;
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
void put(std::string& out, std::uint64_t v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
void put(std::string& out, std::int64_t v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
void put(std::string& out, const std::optional<std::uint64_t>& v) {
  if (v) put(out, *v);
}
void put(std::string& out, bool v) { out += v ? '1' : '0'; }
void put(std::string& out, const std::string& v) { out += v; }

/// Writes `path` afresh with what `fill` writes (write_file_atomically).
void replace_file(const std::filesystem::path& path, const std::function<void(std::ostream&)>& fill) {
  std::ostringstream f;
  fill(f);
  write_file_atomically(path, f.view());
}

// ---------------------------------------------------------------- cells in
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

void parse(std::string_view s, cell::Count& v, const CellPlace& at) { parse_integer(s, v, at); }
void parse(std::string_view s, cell::Index& v, const CellPlace& at) { parse_integer(s, v, at); }
void parse(std::string_view s, cell::OptCount& v, const CellPlace& at) {
  if (s.empty()) {
    v.reset();
    return;
  }
  std::uint64_t x = 0;
  parse_integer(s, x, at);
  v = x;
}
void parse(std::string_view s, cell::Flag& v, const CellPlace& at) {
  if (s != "0" && s != "1") throw ResultsError(at.prefix() + ": '" + std::string(s) + "' is not 0 or 1");
  v = s == "1";
}
void parse(std::string_view s, cell::Real& v, const CellPlace& at) {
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
void parse(std::string_view s, cell::Text& v, const CellPlace&) { v.assign(s); }

constexpr std::size_t kAbsent = ~std::size_t{0};

/// Columns a file may lack (the assessment columns of a single-assessment study).
bool optional_column(std::string_view name) { return name == "feature" || name == "crossings"; }
/// Columns of a study with a random damage case only.
bool damage_column(std::string_view name) { return name.starts_with("damage_"); }

/// The score columns of samples.csv: present for the study's score kinds only.
bool score_column(std::string_view name) {
  for (ScoreKind k : kScoreKinds)
    if (name == to_string(k)) return true;
  return false;
}

/// Which optional column groups a file has: the assessment columns, the
/// drawn-damage columns, the score columns of these kinds (none if null).
struct Columns {
  bool optional = true;
  bool damage = false;
  const std::vector<std::string>* scores = nullptr;
};

/// Whether a file written with these columns carries column `name`.
bool written(std::string_view name, const Columns& c) {
  if (score_column(name)) return c.scores && std::find(c.scores->begin(), c.scores->end(), name) != c.scores->end();
  if (damage_column(name)) return c.damage;
  return c.optional || !optional_column(name);
}

std::vector<std::string> score_names(const Study& study) {
  std::vector<std::string> out;
  for (ScoreKind k : study.scores.kinds) out.emplace_back(to_string(k));
  return out;
}

double& score_cell(SampleRow& row, ScoreKind k) {
  switch (k) {
    case ScoreKind::mahalanobis: return row.mahalanobis;
    case ScoreKind::pca: return row.pca;
    case ScoreKind::regressed: return row.regressed;
    case ScoreKind::joint: break;
  }
  return row.joint;
}

/// Positions of a file's columns (the X-macro's order) in its header;
/// kAbsent for a missing optional column.
template <std::size_t N>
std::array<std::size_t, N> locate_columns(const std::vector<std::string_view>& header,
                                          const std::array<const char*, N>& names, const std::string& file) {
  std::array<std::size_t, N> at{};
  for (std::size_t k = 0; k < N; ++k) {
    const auto it = std::find(header.begin(), header.end(), std::string_view(names[k]));
    if (it == header.end() && (optional_column(names[k]) || damage_column(names[k]) || score_column(names[k]))) {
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

#define DRIVEBY_NAME(name, kind, ...) #name,
constexpr std::array kSampleColumns{DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_NAME)};
constexpr std::array kScenarioColumns{DRIVEBY_SCENARIOS_COLUMNS(DRIVEBY_NAME)};
constexpr std::array kCrossingColumns{DRIVEBY_CROSSINGS_COLUMNS(DRIVEBY_NAME)};
#undef DRIVEBY_NAME

template <std::size_t N>
std::string header_of(const std::array<const char*, N>& names, const Columns& columns = {}) {
  std::string h;
  for (std::size_t k = 0; k < N; ++k)
    if (written(names[k], columns)) h += (h.empty() ? "" : ",") + std::string(names[k]);
  return h + "\n";
}

// Every cell of a row, in its file's column order (const or not).
#define DRIVEBY_VISIT(name, kind, ...) f(#name, row.name);
template <class Row, class F>
  requires std::same_as<std::remove_const_t<Row>, ScenarioRow>
void for_each_cell(Row& row, F&& f) {
  DRIVEBY_SCENARIOS_COLUMNS(DRIVEBY_VISIT)
}
template <class Row, class F>
  requires std::same_as<std::remove_const_t<Row>, CrossingRow>
void for_each_cell(Row& row, F&& f) {
  DRIVEBY_CROSSINGS_COLUMNS(DRIVEBY_VISIT)
}
#undef DRIVEBY_VISIT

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

void set_draw(const CrossingDraw& d, cell::Real& speed, cell::Real& payload, cell::Real& ei, cell::OptCount& scenario,
              cell::OptCount& sample, cell::OptCount& substream) {
  speed = d.speed_kmh;
  payload = d.payload;
  ei = d.ei_factor;
  const bool profile = d.track != TrackClass::none;
  scenario = profile ? cell::OptCount(d.profile.scenario) : std::nullopt;
  sample = profile ? cell::OptCount(d.profile.sample) : std::nullopt;
  substream = profile ? cell::OptCount(static_cast<std::uint64_t>(d.profile.substream)) : std::nullopt;
}

CrossingRow crossing_row(const char* role, const CrossingDraw& d, std::uint32_t index) {
  CrossingRow r;
  r.role = role;
  r.index = index;
  r.speed_kmh = d.speed_kmh;
  r.payload = d.payload;
  r.ei_factor = d.ei_factor;
  r.damage = d.damage;
  if (d.track != TrackClass::none) {
    r.profile_scenario = d.profile.scenario;
    r.profile_sample = d.profile.sample;
    r.profile_substream = d.profile.substream;
    r.profile_crossing = d.profile.crossing;
  }
  r.noise_scenario = d.noise.scenario;
  r.noise_sample = d.noise.sample;
  r.noise_substream = d.noise.substream;
  r.noise_crossing = d.noise.crossing;
  r.paired_noise_scenario = d.paired_noise.scenario;
  r.paired_noise_sample = d.paired_noise.sample;
  r.paired_noise_substream = d.paired_noise.substream;
  r.paired_noise_crossing = d.paired_noise.crossing;
  return r;
}

std::string describe(std::uint64_t scenario, std::uint64_t sample) {
  return "sample " + std::to_string(sample) + " of scenario " + std::to_string(scenario);
}

/// A block for messages: the sample, and its (feature, n) when the layout has several.
std::string describe(const SamplesLayout& layout, std::uint64_t scenario, std::uint64_t sample, std::size_t v,
                     std::size_t a) {
  std::string s = describe(scenario, sample);
  if (layout.variants.size() * layout.crossings.size() > 1)
    s += " (feature '" + layout.variants[v] + "', crossings " + std::to_string(layout.crossings[a]) + ")";
  return s;
}

/// Emits the rows of one assessment: frames rows, or one failed row.
void assessment_rows(SampleRow& row, bool ok, const std::vector<double>& di, const std::vector<double>& position,
                     const Study& study, const std::vector<std::vector<double>>& scores,
                     const std::function<void(const SampleRow&)>& on_row) {
  if (!ok || di.empty() || scores.size() != study.scores.kinds.size()) {
    row.ok = false;
    row.frame = -1;
    row.position = row.di = row.di_max = row.di_max_position = kNaN;
    for (ScoreKind k : study.scores.kinds) score_cell(row, k) = kNaN;
    on_row(row);
    return;
  }
  std::size_t jmax = 0;
  for (std::size_t j = 1; j < di.size(); ++j)
    if (di[j] > di[jmax]) jmax = j;
  row.ok = true;
  row.di_max = di[jmax];
  row.di_max_position = position[jmax];
  for (std::size_t j = 0; j < di.size(); ++j) {
    row.frame = static_cast<std::int64_t>(j);
    row.position = position[j];
    row.di = di[j];
    for (std::size_t k = 0; k < scores.size(); ++k) score_cell(row, study.scores.kinds[k]) = scores[k][j];
    on_row(row);
  }
}

}  // namespace

double score_of(const SampleRow& row, ScoreKind k) { return score_cell(const_cast<SampleRow&>(row), k); }

std::string samples_header() { return header_of(kSampleColumns, Columns{false}); }
std::string samples_header(const Study& study) {
  const std::vector<std::string> names = score_names(study);
  return header_of(kSampleColumns, Columns{multi_assessment(study), random_damage(study), &names});
}

void append_row(std::string& out, const SampleRow& row, bool assessment_columns, bool damage_columns) {
  put_row(out, row, Columns{assessment_columns, damage_columns});
}

void set_damage(const std::vector<vtbi::DamageRegion>& regions, cell::Text& cell_regions, cell::OptCount& count,
                cell::Real& severity, cell::Real& position, cell::Real& length) {
  cell_regions.clear();
  const vtbi::DamageRegion* worst = nullptr;
  for (const auto& r : regions) {
    if (!cell_regions.empty()) cell_regions += ';';
    put(cell_regions, r.position);
    cell_regions += ':';
    put(cell_regions, r.length);
    cell_regions += ':';
    put(cell_regions, r.severity);
    if (r.severity > 0.0 && (!worst || r.severity > worst->severity)) worst = &r;
  }
  count = regions.size();
  severity = worst ? worst->severity : 0.0;
  position = worst ? worst->position : kNaN;
  length = worst ? worst->length : kNaN;
}

SamplesLayout samples_layout(const Study& study) {
  SamplesLayout l{static_cast<std::uint64_t>(scenarios(study).size()), study.samples, study.features.frames, {}, {}, {}};
  for (const auto& v : feature_variants(study)) l.variants.push_back(v.name);
  l.crossings = study.assessment.crossings;
  l.scores = score_names(study);
  return l;
}

void for_each_sample_row(const Study& study, const SampleResult& r, const std::function<void(const SampleRow&)>& on_row) {
  SampleRow row;
  row.scenario = r.draw.scenario;
  row.sample = r.draw.sample;
  set_draw(r.draw.test, row.speed_kmh, row.payload, row.ei_factor, row.profile_scenario, row.profile_sample,
           row.profile_substream);
  set_draw(r.draw.reference, row.ref_speed_kmh, row.ref_payload, row.ref_ei_factor, row.ref_profile_scenario,
           row.ref_profile_sample, row.ref_profile_substream);
  if (random_damage(study))
    set_damage(crossing_damage(study, r.draw.test), row.damage_regions, row.damage_count, row.damage_severity,
               row.damage_position, row.damage_length);
  if (r.assessments.empty()) {
    assessment_rows(row, r.ok, r.di, r.position, study, r.scores, on_row);
    return;
  }
  const std::vector<FeatureVariant> variants = feature_variants(study);
  for (const AssessmentResult& a : r.assessments) {
    row.feature = variants.at(a.variant).name;
    row.crossings = a.crossings;
    assessment_rows(row, a.ok, a.di, a.position, study, a.scores, on_row);
  }
}

void append_sample_rows(std::string& out, const Study& study, const SampleResult& r) {
  const std::vector<std::string> names = score_names(study);
  const Columns with{multi_assessment(study), random_damage(study), &names};
  for_each_sample_row(study, r, [&](const SampleRow& row) { put_row(out, row, with); });
}

std::vector<std::string> samples_columns(const Study& study) {
  const std::vector<std::string> names = score_names(study);
  const Columns with{multi_assessment(study), random_damage(study), &names};
  std::vector<std::string> out;
  for (const char* c : kSampleColumns)
    if (written(c, with)) out.emplace_back(c);
  return out;
}

std::string_view samples_unit(std::string_view column) {
#define DRIVEBY_UNIT(name, kind, unit) \
  if (column == #name) return unit;
  DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_UNIT)
#undef DRIVEBY_UNIT
  return "";
}

namespace {

/// The window columns of crossings.csv: `window`, then `window_<name>` per further variant.
std::string window_header(const Study* study) {
  std::string h = "window";
  if (study) {
    const std::vector<FeatureVariant> variants = feature_variants(*study);
    for (std::size_t v = 1; v < variants.size(); ++v) h += ",window_" + variants[v].name;
  }
  return h;
}

/// A crossings.csv row: the crossing's cells (put_row), then its windows
/// (an empty cell where the frames do not fit the record).
void put_crossing(std::string& out, const CrossingRow& r, const Columns& columns,
                  const std::vector<std::uint64_t>& windows) {
  put_row(out, r, columns);
  out.pop_back();  // put_row's '\n'
  for (std::uint64_t w : windows) {
    out += ',';
    if (w > 0) out += std::to_string(w);
  }
  out += '\n';
}

}  // namespace

std::string crossings_header() {
  std::string h = header_of(kCrossingColumns);
  h.pop_back();
  return h + "," + window_header(nullptr) + "\n";
}
std::string crossings_header(const Study& study) {
  std::string h = header_of(kCrossingColumns, Columns{true, random_damage(study)});
  h.pop_back();
  return h + "," + window_header(&study) + "\n";
}

void append_crossing_rows(std::string& out, const Study& study, std::uint64_t index,
                          const CrossingWindows& windows) {
  const std::uint64_t scenario = index / study.samples, sample = index % study.samples;
  const bool damage = random_damage(study);
  auto put_role = [&](Role role, const char* name, std::uint64_t count) {
    for (std::uint64_t k = 0; k < count; ++k) {
      const auto k32 = static_cast<std::uint32_t>(k);
      const CrossingDraw d = draw_crossing(study, scenario, sample, role, k32);
      CrossingRow r = crossing_row(name, d, k32);
      r.scenario = scenario;
      r.sample = sample;
      if (damage)
        set_damage(crossing_damage(study, d), r.damage_regions, r.damage_count, r.damage_severity, r.damage_position,
                   r.damage_length);
      put_crossing(out, r, Columns{true, damage}, windows.at(d.speed_kmh));
    }
  };
  if (study.reference == ReferenceMode::fresh) put_role(Role::reference, "reference", study.assessment.reference_crossings);
  put_role(Role::test, "test", study.assessment.max_crossings());
}

void write_crossings_head(const std::filesystem::path& path, const Study& study, std::uint64_t samples_done) {
  replace_file(path, [&](std::ostream& f) {
    std::string out = crossings_header(study);
    const bool damage = random_damage(study);
    CrossingWindows windows(study);
    // Crossings of a (speed, track class) group, shared by its samples.
    auto put_groups = [&](const char* role, std::uint64_t count, auto draw) {
      for (std::size_t v = 0; v < study.speeds_kmh.size(); ++v)
        for (std::size_t t = 0; t < study.track_classes.size(); ++t)
          for (std::uint64_t j = 0; j < count; ++j) {
            const auto j32 = static_cast<std::uint32_t>(j);
            const CrossingDraw d = draw(study, v, t, j32);
            CrossingRow r = crossing_row(role, d, j32);
            r.group = baseline_group(study, v, t);
            if (damage)
              set_damage({}, r.damage_regions, r.damage_count, r.damage_severity, r.damage_position, r.damage_length);
            put_crossing(out, r, Columns{true, damage}, windows.at(d.speed_kmh));
          }
    };
    if (study.reference == ReferenceMode::baseline)
      put_groups("baseline", study.assessment.reference_crossings, baseline_reference);
    if (study.scores.enabled()) put_groups("training", study.scores.training_crossings, training_crossing);
    for (std::uint64_t g = 0; g < samples_done; ++g) {
      append_crossing_rows(out, study, g, windows);
      if (out.size() > (1u << 20)) {
        f << out;
        out.clear();
      }
    }
    f << out;
  });
}

namespace {

/// A random case in scenarios.csv: the largest severity any draw can reach,
/// the middle of that region's positions and its longest length, the most
/// regions a sample can draw (what was drawn: samples.csv).
void describe_random(const DamageCase& d, ScenarioRow& row) {
  const RandomDamageRegion* worst = &d.random_regions.front();
  for (const auto& r : d.random_regions)
    if (support_high(r.severity) > support_high(worst->severity)) worst = &r;
  row.regions = d.count ? static_cast<std::uint64_t>(std::max(0.0, std::round(support_high(*d.count))))
                        : d.random_regions.size();
  row.severity = support_high(worst->severity);
  row.position = 0.5 * (support_low(worst->position) + support_high(worst->position));
  row.length = support_high(worst->length);
}

}  // namespace

std::string scenarios_csv(const Study& study) {
  std::string out = header_of(kScenarioColumns);
  for (const auto& sc : scenarios(study)) {
    const DamageCase& d = study.damage[sc.damage];
    // The most severe region describes the case (all regions: study.json).
    const vtbi::DamageRegion* worst = nullptr;
    std::size_t n = 0;
    for (const auto& r : d.regions)
      if (r.severity > 0.0) {
        ++n;
        if (!worst || r.severity > worst->severity) worst = &r;
      }
    ScenarioRow row;
    row.scenario = sc.id;
    row.speed_kmh = study.speeds_kmh[sc.speed];
    row.track_class = to_string(study.track_classes[sc.track]);
    row.damage = d.name;
    row.regions = n;
    row.severity = worst ? worst->severity : 0.0;
    row.position = worst ? worst->position : kNaN;
    row.length = worst ? worst->length : kNaN;
    row.samples = study.samples;
    if (d.random()) describe_random(d, row);
    put_row(out, row);
  }
  return out;
}

std::vector<ScenarioRow> read_scenarios(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ResultsError(file + ": cannot be read");
  std::string line;
  std::vector<std::string_view> cells;
  std::vector<std::string> header_names;
  std::vector<std::string_view> header;
  std::array<std::size_t, kScenarioColumns.size()> at{};
  std::vector<ScenarioRow> out;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (in.eof()) break;  // a last line without '\n': cut mid-write
    if (line_no == 1) strip_bom(line);
    if (trim(line).empty()) continue;
    split(line, cells);
    if (header.empty()) {
      header_names.assign(cells.begin(), cells.end());
      header.assign(header_names.begin(), header_names.end());
      at = locate_columns(header, kScenarioColumns, file);
      continue;
    }
    const std::string where = file + ":" + std::to_string(line_no) + ": ";
    if (cells.size() != header.size())
      throw ResultsError(where + "malformed row: " + std::to_string(cells.size()) + " cells, the header has " +
                         std::to_string(header.size()));
    ScenarioRow r;
    parse_row(cells, at, r, file, line_no);
    if (r.scenario != out.size()) throw ResultsError(where + "scenario ids must be 0, 1, 2, ... in order");
    if (!(r.severity >= 0.0 && r.severity < 1.0)) throw ResultsError(where + "severity must lie in [0, 1)");
    if (!std::isfinite(r.speed_kmh)) throw ResultsError(where + "column 'speed_kmh' is empty");
    if (!r.healthy() && !std::isfinite(r.position)) throw ResultsError(where + "a damaged scenario needs a position");
    out.push_back(std::move(r));
  }
  if (in.bad()) throw ResultsError(file + ": read error");
  if (header.empty()) throw ResultsError(file + ": empty file (no header)");
  if (out.empty()) throw ResultsError(file + ": no scenarios");
  return out;
}

SampleBlocks::SampleBlocks(const SamplesLayout& layout, std::string file,
                           const std::function<void(const SampleView&)>& on_sample, const SamplesReadOptions& options,
                           bool rows)
    : layout_(layout), file_(std::move(file)), on_sample_(on_sample), options_(options), row_numbers_(rows) {
  if (layout.variants.empty() || layout.crossings.empty())
    throw ResultsError(file_ + ": the study declares no feature variant or no crossings");
}

std::string SampleBlocks::where(std::size_t at) const {
  return row_numbers_ ? file_ + ": row " + std::to_string(at) + ": " : file_ + ":" + std::to_string(at) + ": ";
}

std::string SampleBlocks::describe_key(std::uint64_t key) const {
  const std::uint64_t V = layout_.variants.size(), N = layout_.crossings.size();
  const std::uint64_t g = key / (V * N);
  return describe(layout_, g / layout_.samples_per_scenario, g % layout_.samples_per_scenario,
                  static_cast<std::size_t>(key / N % V), static_cast<std::size_t>(key % N));
}

// The blocks emitted so far have strictly increasing global keys: a repeat
// is found by binary search.
void SampleBlocks::take(SampleRow&& r, std::size_t at, std::uintmax_t end) {
  const SamplesLayout& layout = layout_;
  const std::uint64_t V = layout.variants.size(), N = layout.crossings.size();
  auto key_of = [&](std::uint64_t scenario, std::uint64_t sample, std::size_t v, std::size_t a) {
    return ((scenario * layout.samples_per_scenario + sample) * V + v) * N + a;
  };
  const std::string where = this->where(at);
  if (r.ok) {
    if (!std::isfinite(r.position)) throw ResultsError(where + "column 'position' is empty or not finite");
    auto good = [&](double v) { return v >= 0.0 && (!options_.finite_di || v <= kMaxResultValue); };
    const std::string bound = ", at most " + readable_number(kMaxResultValue);
    if (!good(r.di))
      throw ResultsError(where + "column 'di': the DI must be finite and >= 0" + bound +
                         (std::isnan(r.di) ? std::string(" (the cell is empty)") : " (got " + readable_number(r.di) + ")"));
    if (!std::isnan(r.di_max) && !good(r.di_max))
      throw ResultsError(where + "column 'di_max': the DI must be finite and >= 0" + bound + " (got " +
                         readable_number(r.di_max) + ")");
    for (ScoreKind k : kScoreKinds) {
      const std::string name = to_string(k);
      if (std::find(layout.scores.begin(), layout.scores.end(), name) == layout.scores.end()) continue;
      const double v = score_cell(r, k);
      if (!(v >= 0.0 && v <= kMaxResultValue))
        throw ResultsError(where + "column '" + name + "': a score must be finite and >= 0" + bound +
                           (std::isnan(v) ? std::string(" (the cell is empty)") : " (got " + readable_number(v) + ")"));
    }
  }
  const auto vit = std::find(layout.variants.begin(), layout.variants.end(), r.feature);
  if (vit == layout.variants.end())
    throw ResultsError(where + "column 'feature': '" + r.feature + "' is not a feature variant of the study");
  const auto nit = std::find(layout.crossings.begin(), layout.crossings.end(), r.crossings);
  if (nit == layout.crossings.end())
    throw ResultsError(where + "column 'crossings': " + std::to_string(r.crossings) +
                       " is not a number of crossings of the study's assessment");
  const std::size_t variant = static_cast<std::size_t>(vit - layout.variants.begin());
  const std::size_t assessment = static_cast<std::size_t>(nit - layout.crossings.begin());
  const bool same = !rows_.empty() && rows_.front().scenario == r.scenario && rows_.front().sample == r.sample &&
                    variant_ == variant && assessment_ == assessment;
  if (!rows_.empty() && !same)
    throw ResultsError(this->where(first_at_) +
                       describe(layout, rows_.front().scenario, rows_.front().sample, variant_, assessment_) +
                       " has " + std::to_string(rows_.size()) + " frame rows, study.json says " +
                       std::to_string(layout.frames));
  if (rows_.empty()) {
    if (r.scenario >= layout.scenarios)
      throw ResultsError(where + "scenario " + std::to_string(r.scenario) + " is not in scenarios.csv");
    if (r.sample >= layout.samples_per_scenario)
      throw ResultsError(where + describe(r.scenario, r.sample) + ": more samples than study.json declares (" +
                         std::to_string(layout.samples_per_scenario) + " per scenario, ids 0 to " +
                         std::to_string(layout.samples_per_scenario - 1) + ")");
    const std::uint64_t key = key_of(r.scenario, r.sample, variant, assessment);
    if (have_last_ && key <= last_key_) {
      const bool several = V * N > 1;
      if (std::binary_search(seen_.begin(), seen_.end(), key))
        throw ResultsError(where + "duplicate: " + describe_key(key) +
                           (several ? " appears a second time (each (scenario, sample, feature, crossings) once)"
                                    : " appears a second time (each (scenario, sample) pair once)"));
      throw ResultsError(where + "out of order: " + describe_key(key) + " comes after " + describe_key(last_key_) +
                         (several ? " (rows are in scenario, sample, feature (study order), crossings order)"
                                  : " (rows are in scenario, sample order)"));
    }
    first_at_ = at;
    variant_ = variant;
    assessment_ = assessment;
  }
  if (r.ok) {
    if (r.frame != static_cast<std::int64_t>(rows_.size()))
      throw ResultsError(where + "frames out of order: " + describe(layout, r.scenario, r.sample, variant, assessment) +
                         " has frame " + std::to_string(r.frame) + " where frame " + std::to_string(rows_.size()) +
                         " belongs");
  } else if (!rows_.empty()) {
    throw ResultsError(where + describe(layout, r.scenario, r.sample, variant, assessment) +
                       " has rows with ok = 1 and ok = 0");
  }
  const bool ok = r.ok;
  rows_.push_back(std::move(r));
  if (!ok || rows_.size() == layout.frames) {
    last_key_ = key_of(rows_.front().scenario, rows_.front().sample, variant_, assessment_);
    have_last_ = true;
    seen_.push_back(last_key_);
    SampleView v;
    v.scenario = rows_.front().scenario;
    v.sample = rows_.front().sample;
    v.variant = variant_;
    v.assessment = assessment_;
    v.feature = rows_.front().feature;
    v.crossings = rows_.front().crossings;
    v.ok = rows_.front().ok;
    v.rows = rows_;
    v.line = first_at_;
    v.end_byte = end;
    on_sample_(v);
    ++samples_;
    valid_end_ = end;
    rows_.clear();
  }
}

SamplesReadSummary read_samples(const std::filesystem::path& path, const SamplesLayout& layout,
                                const std::function<void(const SampleView&)>& on_sample,
                                const SamplesReadOptions& options) {
  if (path.extension() == ".h5") return read_samples_hdf5(path, layout, on_sample, options);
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

ResumeScan scan_samples(const std::filesystem::path& path, const Study& study, const SamplesOutput& output) {
  ResumeScan scan;
  const std::string header = samples_header(study);
  const bool h5 = path.extension() == ".h5";
  if (h5) {
    scan.file_rows = check_hdf5_for_resume(path, study, output);
  } else {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw ResultsError(path.string() + ": cannot open for reading");
    std::string head(header.size(), '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    if (head != header) {
      if (head.size() < header.size() && header.compare(0, head.size(), head) == 0) {
        std::error_code ec;
        scan.file_bytes = std::filesystem::file_size(path, ec);
        return scan;  // cut in the header
      }
      throw ResultsError(path.string() + ": the header is not that of a driveby study's samples.csv");
    }
  }
  const SamplesLayout layout = samples_layout(study);
  const std::uint64_t per_sample = layout.variants.size() * layout.crossings.size();
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  std::uint64_t expect = 0;  // next block, in (sample, variant, n) order
  std::uint64_t failed = 0;  // samples with a failed block, up to the current one
  bool sample_ok = true;     // no failed block in the current sample so far
  bool stopped = false;
  SamplesReadOptions o;
  o.drop_bad_last_line = true;
  o.finite_di = false;
  const SamplesReadSummary sum = read_samples(
      path, layout,
      [&](const SampleView& v) {
        if (stopped) return;
        const std::uint64_t key =
            ((v.scenario * study.samples + v.sample) * layout.variants.size() + v.variant) * layout.crossings.size() +
            v.assessment;
        if (key != expect) {
          if (!h5 && v.end_byte == size) {  // a damaged last row: dropped like a partial one
            stopped = true;
            return;
          }
          throw ResultsError(path.string() + (h5 ? ": row " : ":") + std::to_string(v.line) + ": " +
                             describe(layout, v.scenario, v.sample, v.variant, v.assessment) +
                             " is not the next sample in order (expected global sample " +
                             std::to_string(expect / per_sample) + ")");
        }
        if (expect % per_sample == 0) sample_ok = true;
        sample_ok = sample_ok && v.ok;
        ++expect;
        if (expect % per_sample == 0) {  // the sample's last block: it is complete
          failed += sample_ok ? 0 : 1;
          scan.samples_done = expect / per_sample;
          scan.samples_failed = failed;
          scan.valid_bytes = v.end_byte;
        }
      },
      o);
  scan.file_bytes = sum.file_bytes;
  if (h5) {  // rows, not bytes
    scan.rows = scan.valid_bytes;
    scan.valid_bytes = 0;
  } else if (scan.samples_done == 0) {
    scan.valid_bytes = header.size();
  }
  return scan;
}

}  // namespace driveby::montecarlo

namespace driveby::montecarlo {

const char* to_string(SamplesFormat f) { return f == SamplesFormat::hdf5 ? "hdf5" : "csv"; }
const char* samples_file_name(SamplesFormat f) { return f == SamplesFormat::hdf5 ? "samples.h5" : "samples.csv"; }

void write_file_atomically(const std::filesystem::path& path, std::string_view text) {
  const std::string tmp = path.string() + ".tmp." + std::to_string(::getpid());
  auto fail = [&](const std::string& what, int err) {
    ::unlink(tmp.c_str());
    throw ResultsError(path.string() + ": " + what + " (" + tmp + "): " + std::strerror(err) + " (errno " +
                       std::to_string(err) + ")");
  };
  // A leftover of this name (an earlier process of this pid, or a planted
  // link) goes first; unlink removes a symlink itself, never its target.
  if (::unlink(tmp.c_str()) != 0 && errno != ENOENT) fail("cannot remove the leftover temporary file", errno);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    throw ResultsError(path.string() + ": cannot create its temporary file " + tmp + ": " + std::strerror(err) +
                       " (errno " + std::to_string(err) + ")");
  }
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail("write failed", err);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) fail("write failed", errno);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot rename the finished temporary file into place", errno);
}

AppendedFile::AppendedFile(const std::filesystem::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd_ < 0) throw ResultsError(path.string() + ": cannot open for appending: " + std::strerror(errno));
}

AppendedFile::~AppendedFile() {
  if (fd_ >= 0) ::close(fd_);
}

void AppendedFile::write(std::string_view bytes) {
  const char* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      throw ResultsError(path_.string() + ": write failed: " + std::strerror(err) + " (errno " + std::to_string(err) +
                         ")");
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

void AppendedFile::close() {
  const int fd = fd_;
  fd_ = -1;
  if (fd >= 0 && ::close(fd) != 0) throw ResultsError(path_.string() + ": close failed: " + std::strerror(errno));
}

void CrossingsWriter::append(std::span<const SampleResult> samples) {
  buffer_.clear();
  for (const auto& r : samples) append_crossing_rows(buffer_, study_, r.index, windows_);
  file_.write(buffer_);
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

std::unique_ptr<SamplesWriter> open_samples_writer(const std::filesystem::path& path, const Study& study,
                                                   const SamplesOutput& output, const ResumeScan& scan) {
  if (output.format == SamplesFormat::hdf5) return open_hdf5_writer(path, study, output, scan);
  if (output.features)
    throw ResultsError(path.string() + ": the features need samples.h5 (output.format = \"hdf5\")");
  return std::make_unique<CsvSamplesWriter>(path, study, scan);
}

}  // namespace driveby::montecarlo
