#include "montecarlo/results.hpp"

#include "montecarlo/csv_rows.hpp"
#include "montecarlo/samples_csv.hpp"
#include "montecarlo/samples_hdf5.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <string_view>

namespace driveby::montecarlo {

using namespace csv_rows;

namespace {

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

}  // namespace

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

SamplesReadSummary read_samples(const std::filesystem::path& path, const SamplesLayout& layout,
                                const std::function<void(const SampleView&)>& on_sample,
                                const SamplesReadOptions& options) {
  if (format_of(path) == SamplesFormat::hdf5) return read_samples_hdf5(path, layout, on_sample, options);
  return read_samples_csv(path, layout, on_sample, options);
}

std::optional<std::string> samples_study_hash(const std::filesystem::path& path) {
  if (format_of(path) == SamplesFormat::hdf5) return hdf5_study_hash(path);
  return std::nullopt;
}

ResumeScan scan_samples(const std::filesystem::path& path, const Study& study, const SamplesOutput& output) {
  ResumeScan scan;
  const bool h5 = format_of(path) == SamplesFormat::hdf5;
  if (h5) {
    scan.file_rows = check_hdf5_for_resume(path, study, output);
  } else if (!check_csv_for_resume(path, study, scan)) {
    return scan;  // cut in the header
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
                             describe_block(layout, v.scenario, v.sample, v.variant, v.assessment) +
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
    scan.valid_bytes = samples_header(study).size();
  }
  return scan;
}

void CrossingsWriter::append(std::span<const SampleResult> samples) {
  buffer_.clear();
  for (const auto& r : samples) append_crossing_rows(buffer_, study_, r.index, windows_);
  file_.write(buffer_);
}

std::unique_ptr<SamplesWriter> open_samples_writer(const std::filesystem::path& path, const Study& study,
                                                   const SamplesOutput& output, const ResumeScan& scan) {
  if (output.format == SamplesFormat::hdf5) return open_hdf5_writer(path, study, output, scan);
  if (output.features)
    throw ResultsError(path.string() + ": the features need samples.h5 (output.format = \"hdf5\")");
  return open_csv_writer(path, study, scan);
}

}  // namespace driveby::montecarlo
