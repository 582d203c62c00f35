#include "montecarlo/results_schema.hpp"

#include "kernels/common/format.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

namespace driveby::montecarlo {

namespace cell {
void put(std::string& out, double v) {
  if (!std::isnan(v)) append_shortest(out, v);  // NaN: an empty cell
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
}  // namespace cell

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using cell::put;

double& score_cell(SampleRow& row, ScoreKind k) {
  switch (k) {
    case ScoreKind::mahalanobis: return row.mahalanobis;
    case ScoreKind::pca: return row.pca;
    case ScoreKind::regressed: return row.regressed;
    case ScoreKind::joint: break;
  }
  return row.joint;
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

std::string describe(std::uint64_t scenario, std::uint64_t sample) {
  return "sample " + std::to_string(sample) + " of scenario " + std::to_string(scenario);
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

bool optional_column(std::string_view name) { return name == "feature" || name == "crossings"; }
bool damage_column(std::string_view name) { return name.starts_with("damage_"); }

bool score_column(std::string_view name) {
  for (ScoreKind k : kScoreKinds)
    if (name == to_string(k)) return true;
  return false;
}

bool may_be_absent(std::string_view name) {
  return optional_column(name) || damage_column(name) || score_column(name);
}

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

StudyColumns::StudyColumns(const Study& study)
    : scores(score_names(study)), columns{multi_assessment(study), random_damage(study), &scores} {}

std::string describe_block(const SamplesLayout& layout, std::uint64_t scenario, std::uint64_t sample, std::size_t v,
                           std::size_t a) {
  std::string s = describe(scenario, sample);
  if (layout.variants.size() * layout.crossings.size() > 1)
    s += " (feature '" + layout.variants[v] + "', crossings " + std::to_string(layout.crossings[a]) + ")";
  return s;
}

double score_of(const SampleRow& row, ScoreKind k) { return score_cell(const_cast<SampleRow&>(row), k); }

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

std::vector<std::string> samples_columns(const Study& study) {
  const StudyColumns with(study);
  std::vector<std::string> out;
  for (const char* c : kSampleColumns)
    if (written(c, with.columns)) out.emplace_back(c);
  return out;
}

std::string_view samples_unit(std::string_view column) {
#define DRIVEBY_UNIT(name, kind, unit) \
  if (column == #name) return unit;
  DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_UNIT)
#undef DRIVEBY_UNIT
  return "";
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
  return describe_block(layout_, g / layout_.samples_per_scenario, g % layout_.samples_per_scenario,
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
                       describe_block(layout, rows_.front().scenario, rows_.front().sample, variant_, assessment_) +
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
      throw ResultsError(where + "frames out of order: " + describe_block(layout, r.scenario, r.sample, variant, assessment) +
                         " has frame " + std::to_string(r.frame) + " where frame " + std::to_string(rows_.size()) +
                         " belongs");
  } else if (!rows_.empty()) {
    throw ResultsError(where + describe_block(layout, r.scenario, r.sample, variant, assessment) +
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

const char* to_string(SamplesFormat f) { return f == SamplesFormat::hdf5 ? "hdf5" : "csv"; }
std::optional<SamplesFormat> samples_format_named(std::string_view name) {
  for (SamplesFormat f : {SamplesFormat::csv, SamplesFormat::hdf5})
    if (name == to_string(f)) return f;
  return std::nullopt;
}
const char* samples_file_name(SamplesFormat f) { return f == SamplesFormat::hdf5 ? "samples.h5" : "samples.csv"; }

SamplesFormat format_of(const std::filesystem::path& file_or_dir) {
  std::error_code ec;
  if (std::filesystem::is_directory(file_or_dir, ec))
    return std::filesystem::exists(file_or_dir / samples_file_name(SamplesFormat::hdf5), ec) ? SamplesFormat::hdf5
                                                                                               : SamplesFormat::csv;
  return file_or_dir.extension() == ".h5" ? SamplesFormat::hdf5 : SamplesFormat::csv;
}

}  // namespace driveby::montecarlo
