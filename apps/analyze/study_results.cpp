#include "apps/analyze/study_results.hpp"

#include "apps/common/csv_table.hpp"
#include "apps/common/directory_lock.hpp"
#include "apps/common/input_error.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <utility>

namespace driveby::app {

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;
using nlohmann::json;

std::string Condition::label() const { return format_number(speed) + "kmh_" + track; }
std::string Condition::text() const { return format_number(speed) + " km/h, track " + track; }

bool StudyResults::random_damage() const {
  for (const bool r : scenario_random)
    if (r) return true;
  return false;
}

namespace {

/// Why a running study's samples file could not be read.
std::string still_running(const fs::path& dir, const fs::path& samples, const std::string& why) {
  return dir.string() + ": the study is still running (its process holds the directory's lock), and " +
         samples.filename().string() + " cannot be read while it is being written (" + why +
         "); the file is not damaged: analyse the study when it has ended, or stop it (Ctrl-C or SIGTERM; --resume "
         "continues it)";
}

/// samples.h5 names the study that wrote it: another study's file of the same
/// shape would otherwise be analysed under this study.json's name.
void check_samples_hash(const fs::path& sm, const std::string& hash, bool running) {
  std::optional<std::string> recorded;
  try {
    recorded = mc::samples_study_hash(sm);
  } catch (const mc::ResultsError& e) {
    throw InputError(running ? still_running(sm.parent_path(), sm, e.what()) : std::string(e.what()));
  }
  if (!recorded) return;  // a format that records no hash
  const std::string& theirs = *recorded;
  if (theirs != hash)
    throw InputError(sm.string() + ": its study_hash " + theirs + " is not study.json's (" + hash +
                     "): the file was written by another study; refusing to analyse it under this study's name");
}

/// The complete blocks (sample, variant, n) of a samples file, in order, and the first gap.
struct BlocksSeen {
  std::uint64_t count = 0, next = 0;
  std::optional<std::uint64_t> first_missing;
  void add(std::uint64_t key) {
    if (key > next && !first_missing) first_missing = next;
    next = key + 1;
    ++count;
  }
};

/// A study.json that says complete must have every sample it counts.
void check_complete(const mc::StudyRecord& record, const mc::SamplesLayout& layout, const BlocksSeen& seen,
                    const fs::path& sm, std::vector<std::string>& warnings) {
  if (!record.samples_total) return;
  const std::uint64_t per = layout.variants.size() * layout.crossings.size();
  const std::uint64_t total = *record.samples_total, want = total * per;
  if (seen.count == want) return;
  const std::uint64_t missing = seen.count < want ? want - seen.count : 0;
  const std::uint64_t first = (seen.first_missing ? *seen.first_missing : seen.next) / per;
  warnings.push_back("study.json says complete with " + std::to_string(total) + " samples, but " +
                     sm.filename().string() + " holds " + std::to_string(seen.count / per) + " whole ones (" +
                     std::to_string(missing / per) + " missing, the first: global sample " + std::to_string(first) +
                     " = scenario " + std::to_string(first / layout.samples_per_scenario) + ", sample " +
                     std::to_string(first % layout.samples_per_scenario) +
                     "): the file was cut or edited; the results cover the samples present only");
}

}  // namespace

const std::vector<double>* StudyResults::values(const std::string& name) const {
  if (name == "di") return &di;
  for (std::size_t k = 0; k < score_names.size(); ++k)
    if (score_names[k] == name) return &score_values[k];
  return nullptr;
}

StudyResults read_study(const fs::path& dir, const StudyReadOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw InputError(dir.string() + ": not a directory (give the --out directory of `driveby study`)");
  const fs::path sj = dir / "study.json", sc = dir / "scenarios.csv";
  auto require = [&](const fs::path& p) {
    if (!fs::exists(p))
      throw InputError(dir.string() + ": not a study's output directory: no " + p.filename().string() +
                       " (run `driveby study STUDY.toml --out DIR` first)");
  };
  require(sj);
  require(sc);
  StudyResults s;
  json document;
  try {
    std::ifstream in(sj);
    document = json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(sj.string() + ": malformed study.json: " + e.what());
  }
  Problem problem;
  if (!mc::read_study_record(document, dir, &s.record, &problem))
    throw InputError(sj.string() + (problem.key.empty() ? ": not a driveby study.json (" + problem.what + ")"
                                                        : ": field '" + problem.key + "' " + problem.what));
  if (!mc::analysable(s.record, &problem))
    throw InputError(sj.string() + ": not a driveby study.json (needs study_hash, seed, frames and "
                                   "samples_per_scenario): field '" + problem.key + "' " + problem.what);
  const mc::StudyRecord& record = s.record;
  // The samples file study.json records (for one of an earlier version:
  // samples.h5 when the folder has one), unless the caller names one.
  const mc::SamplesFormat format = options.source == "h5"    ? mc::SamplesFormat::hdf5
                                   : options.source == "csv" ? mc::SamplesFormat::csv
                                                             : record.samples_file->format;
  const fs::path sm = dir / mc::samples_file_name(format);
  require(sm);
  const std::string status = record.status.value_or("unknown");
  // A study running here holds its directory's lock (apps/study/study_run.cpp).
  const bool running = directory_locked(dir);
  if (running)
    s.warnings.push_back("the study is still running (its process holds the directory's lock): analysing the "
                         "samples written so far");
  else if (status == "running")
    s.warnings.push_back("study status is 'running' but no process holds the directory's lock: the study was "
                         "killed; analysing the samples written so far (--resume continues it)");
  else if (status != "complete")
    s.warnings.push_back("study status is '" + status + "', not 'complete': analysing the samples written so far");
  check_samples_hash(sm, *record.study_hash, running);
  s.frames = *record.frames;
  const std::uint64_t per = *record.samples_per_scenario;

  try {
    s.scenarios = mc::read_scenarios(sc);
  } catch (const mc::ResultsError& e) {
    throw InputError(e.what());
  }
  std::map<std::pair<double, std::string>, std::size_t> cond_index;
  for (const auto& x : s.scenarios) {
    const auto key = std::make_pair(x.speed_kmh, x.track_class);
    auto it = cond_index.find(key);
    if (it == cond_index.end()) {
      it = cond_index.emplace(key, s.conditions.size()).first;
      s.conditions.push_back({x.speed_kmh, x.track_class});
    }
    s.condition_of.push_back(it->second);
  }

  mc::SamplesLayout layout{s.scenarios.size(), per, s.frames, record.variants(), record.crossings(), {}};
  // The score columns ([scores]), each read like the DI.
  std::vector<mc::ScoreKind> kinds;
  for (const std::string& name : record.score_columns.value_or(std::vector<std::string>{})) {
    layout.scores.push_back(name);
    for (mc::ScoreKind k : mc::kScoreKinds)
      if (name == mc::to_string(k)) kinds.push_back(k);
  }
  s.score_names = layout.scores;
  s.score_values.resize(layout.scores.size());
  s.features = layout.variants;
  s.labelled = layout.variants.size() > 1 || layout.variants.front() != "default" ||
               layout.crossings != std::vector<std::uint64_t>{1};
  for (const auto& x : s.scenarios) s.scenario_random.push_back(record.random_case(x.damage));
  mc::SamplesReadSummary sum;
  BlocksSeen seen;
  try {
    sum = mc::read_samples(sm, layout, [&](const mc::SampleView& v) {
      seen.add(((v.scenario * per + v.sample) * layout.variants.size() + v.variant) * layout.crossings.size() +
               v.assessment);
      if (options.on_sample) options.on_sample(v);
      if (!v.ok) {
        ++s.failed;
        return;
      }
      s.sample_scenario.push_back(static_cast<std::uint32_t>(v.scenario));
      s.sample_id.push_back(v.sample);
      s.sample_feature.push_back(static_cast<std::uint32_t>(v.variant));
      s.sample_crossings.push_back(v.crossings);
      const bool drawn = v.scenario < s.scenario_random.size() && s.scenario_random[v.scenario] &&
                         !v.rows.empty() && v.rows.front().damage_count.has_value();
      s.sample_damage_severity.push_back(drawn ? v.rows.front().damage_severity : std::nan(""));
      s.sample_damage_position.push_back(drawn ? v.rows.front().damage_position : std::nan(""));
      s.sample_speed.push_back(v.rows.empty() ? std::nan("") : v.rows.front().speed_kmh);
      s.sample_payload.push_back(v.rows.empty() ? std::nan("") : v.rows.front().payload);
      for (const auto& r : v.rows) {
        s.position.push_back(r.position);
        s.di.push_back(r.di);
        for (std::size_t k = 0; k < s.score_names.size(); ++k)
          s.score_values[k].push_back(mc::score_of(r, kinds[k]));
      }
    });
  } catch (const mc::ResultsError& e) {
    throw InputError(running ? still_running(dir, sm, e.what()) : std::string(e.what()));
  }
  if (status == "complete") check_complete(record, layout, seen, sm, s.warnings);
  if (sum.partial_line) s.warnings.push_back("samples.csv ends in a partial row (study interrupted?): ignored");
  const std::string name = sm.filename().string();
  if (sum.incomplete_last_sample) s.warnings.push_back("the last sample in " + name + " is incomplete: ignored");
  if (sum.rows_past_commit)
    s.warnings.push_back(name + " holds " + std::to_string(sum.rows_past_commit) +
                         " rows past rows_committed (written by a study that was killed or is still running): "
                         "ignored");
  if (s.failed)
    s.warnings.push_back(std::to_string(s.failed) + " failed samples (ok = 0 in samples.csv) are left out");
  if (s.sample_id.empty()) throw InputError(sm.string() + ": no complete samples to analyse");
  return s;
}

}  // namespace driveby::app
