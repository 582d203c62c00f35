#include "montecarlo/study_json.hpp"

#include "montecarlo/json_record.hpp"

#include "montecarlo/study.hpp"

#include <algorithm>
#include <concepts>
#include <type_traits>

namespace driveby::montecarlo {

using nlohmann::json;

// One list of fields per record (json_record.hpp), walked by the reader and
// the writer alike, so that a field cannot be written and not read (or read
// under another name). S is the record or the const record.
template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, GateCountsRecord>
void visit_fields(S& g, F&& f) {
  f("test_crossings", g.test_crossings);
  f("test_kept", g.test_kept);
  f("training_crossings", g.training_crossings);
  f("training_kept", g.training_kept);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, Rank0Record>
void visit_fields(S& r, F&& f) {
  f("received_bytes", r.received_bytes);
  f("received_samples", r.received_samples);
  f("commit_seconds", r.commit_seconds);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, StudyRunRecord>
void visit_fields(S& r, F&& f) {
  f("arithmetic_revision", r.arithmetic_revision);
  f("crossings", r.crossings);
  f("crossings_per_second", r.crossings_per_second);
  f("device", r.device);
  f("error", r.error);
  f("failed_samples", r.failed_samples);
  f("finished", r.finished);
  f("gates", r.gates);
  f("instruction_set", r.instruction_set);
  f("lanes", r.lanes);
  f("next_sample", r.next_sample);
  f("peak_rss_kib", r.peak_rss_kib);
  f("rank0", r.rank0);
  f("ranks", r.ranks);
  f("resumed_at_sample", r.resumed_at_sample);
  f("samples", r.samples);
  f("scoring_seconds", r.scoring_seconds);
  f("simd_width", r.simd_width);
  f("started", r.started);
  f("structures_factorised", r.structures_factorised);
  f("threads", r.threads);
  f("training_crossings", r.training_crossings);
  f("training_failures", r.training_failures);
  f("training_seconds", r.training_seconds);
  f("wall_seconds", r.wall_seconds);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, OutputRecord>
void visit_fields(S& o, F&& f) {
  f("chunk_rows", o.chunk_rows);
  f("features", o.features);
  f("format", o.format);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, DamageCaseRecord>
void visit_fields(S& d, F&& f) {
  f("name", d.name);
  f("random", d.random);
}

template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, SamplesFileRecord>
void visit_fields(S& s, F&& f) {
  f("format", s.format);
  f("name", s.name);
}

/// The top level, less scores.columns (inside `scores`, read and written
/// beside it).
template <class S, class F>
  requires std::same_as<std::remove_const_t<S>, StudyRecord>
void visit_fields(S& s, F&& f) {
  f("assessment", s.assessment);
  f("damage_cases", s.damage_cases);
  f("driveby_version", s.driveby_version);
  f("feature_variants", s.feature_variants);
  f("frames", s.frames);
  f("output", s.output);
  f("outputs", s.outputs);
  f("reference", s.reference);
  f("runs", s.runs);
  f("samples_file", s.samples_file);
  f("samples_per_scenario", s.samples_per_scenario);
  f("samples_total", s.samples_total);
  f("scenarios", s.scenarios);
  f("scores", s.scores);
  f("seed", s.seed);
  f("status", s.status);
  f("streams", s.streams);
  f("study", s.study);
  f("study_file", s.study_file);
  f("study_hash", s.study_hash);
  f("variability", s.variability);
}

namespace {

using json_record::read_value;
using json_record::write_value;

/// What a study.json of an earlier version left to be guessed: a random
/// damage case was one whose resolved grid entry has a count or a region
/// value that is a distribution table.
std::optional<std::vector<DamageCaseRecord>> damage_cases_of(const std::optional<json>& study) {
  if (!study || !study->is_object()) return std::nullopt;
  const auto grid = study->find("grid");
  if (grid == study->end() || !grid->is_object() || !grid->contains("damage") || !(*grid)["damage"].is_array())
    return std::nullopt;
  std::vector<DamageCaseRecord> out;
  for (const auto& d : (*grid)["damage"]) {
    if (!d.is_object() || !d.contains("name") || !d["name"].is_string()) continue;
    bool random = d.contains("count");
    if (d.contains("regions") && d["regions"].is_array())
      for (const auto& g : d["regions"])
        if (g.is_object())
          for (const auto& [k, v] : g.items()) random = random || v.is_object();
    out.push_back({d["name"].get<std::string>(), random});
  }
  return out;
}

/// assessment.crossings, checked: ascending integers >= 1.
bool check_crossings(const json& a, Problem* p) {
  if (!a.is_object() || !a.contains("crossings") || !a["crossings"].is_array() || a["crossings"].empty())
    return fail(p, "assessment.crossings", "must be a non-empty array of integers >= 1");
  std::int64_t last = 0;
  for (const auto& x : a["crossings"]) {
    if (!x.is_number_integer() || x.get<std::int64_t>() <= last)
      return fail(p, "assessment.crossings", "must be ascending integers >= 1");
    last = x.get<std::int64_t>();
  }
  return true;
}

}  // namespace

std::vector<std::uint64_t> StudyRecord::crossings() const {
  if (!assessment || !assessment->contains("crossings")) return {1};
  return (*assessment)["crossings"].get<std::vector<std::uint64_t>>();
}

std::vector<std::string> StudyRecord::variants() const {
  return feature_variants ? *feature_variants : std::vector<std::string>{"default"};
}

bool StudyRecord::random_case(const std::string& damage) const {
  if (!damage_cases) return false;
  for (const DamageCaseRecord& d : *damage_cases)
    if (d.name == damage) return d.random;
  return false;
}

std::uint64_t StudyRecord::samples_recorded() const {
  std::uint64_t recorded = 0;
  for (const StudyRunRecord& r : runs)
    recorded = std::max({recorded, r.next_sample.value_or(0), r.resumed_at_sample.value_or(0)});
  return recorded;
}

json to_json(const StudyRecord& record) {
  json j = write_value(record);
  if (record.score_columns) j["scores"]["columns"] = *record.score_columns;
  return j;
}

std::string study_json_text(const StudyRecord& record) { return to_json(record).dump(2) + "\n"; }

bool read_study_record(const json& document, const std::filesystem::path& dir, StudyRecord* out, Problem* problem) {
  StudyRecord r;
  if (!read_value(document, "", r, problem)) return false;
  if (r.scores && r.scores->is_object() && r.scores->contains("columns")) {
    const json& c = (*r.scores)["columns"];
    std::vector<std::string> columns;
    if (!read_value(c, "scores.columns", columns, problem)) return false;
    for (const std::string& name : columns)
      if (std::none_of(std::begin(kScoreKinds), std::end(kScoreKinds),
                       [&](ScoreKind k) { return name == to_string(k); }))
        return fail(problem, "scores.columns", json(name).dump() + " is not a score (mahalanobis, pca, regressed)");
    r.score_columns = std::move(columns);
    r.scores->erase("columns");
  }
  if (r.feature_variants) {
    if (r.feature_variants->empty()) return fail(problem, "feature_variants", "must be a non-empty array of variant names");
    for (const std::string& v : *r.feature_variants)
      if (v.empty()) return fail(problem, "feature_variants", "must hold non-empty names");
  }
  if (r.assessment && !check_crossings(*r.assessment, problem)) return false;
  if (r.output && r.output->format && !samples_format_named(*r.output->format))
    return fail(problem, "output.format", "must be \"csv\" or \"hdf5\" (got " + json(*r.output->format).dump() + ")");
  // Inferred, for a study.json written before these were recorded.
  if (!r.damage_cases) r.damage_cases = damage_cases_of(r.study);
  if (!r.samples_file) {
    std::optional<SamplesFormat> f;
    if (r.output && r.output->format) f = samples_format_named(*r.output->format);
    else if (!dir.empty()) f = format_of(dir);
    if (f) r.samples_file = SamplesFileRecord{*f, samples_file_name(*f)};
  }
  if (out) *out = std::move(r);
  return true;
}

bool analysable(const StudyRecord& r, Problem* problem) {
  for (auto [key, present] : {std::pair{"study_hash", r.study_hash.has_value()}, std::pair{"seed", r.seed.has_value()},
                              std::pair{"frames", r.frames.has_value()},
                              std::pair{"samples_per_scenario", r.samples_per_scenario.has_value()}})
    if (!present) return fail(problem, key, "is missing");
  if (*r.frames < 1) return fail(problem, "frames", "must be >= 1");
  if (*r.samples_per_scenario < 1) return fail(problem, "samples_per_scenario", "must be >= 1");
  return true;
}

bool resumable(const StudyRecord& previous, const ResumingRun& now, Problem* problem) {
  const std::string theirs = previous.study_hash.value_or("");
  if (theirs != now.study_hash)
    return fail(problem, "study_hash",
                "the directory holds another study (study_hash " + theirs + " from " +
                    previous.study_file.value_or("?") + ", this study " + now.study_file + " has " + now.study_hash +
                    "); refusing to touch its results");
  // AVX2, AVX-512 and the GPU's lane step round alike (all fuse their
  // multiply-adds); SSE2 does not: a study must not mix the two arithmetics
  // in one samples file. On a GPU the host's instruction set does not
  // compute the crossings.
  const bool fused_now = now.gpu || simd::fused_multiply_add(now.instruction_set);
  auto kernel = [](bool gpu, simd::InstructionSet isa) {
    return gpu ? std::string("the GPU's lane step") : "the " + std::string(simd::name(isa)) + " lane kernel";
  };
  for (std::size_t i = 0; i < previous.runs.size(); ++i) {
    const StudyRunRecord& run = previous.runs[i];
    const std::string at = "runs[" + std::to_string(i) + "].";
    if (run.revision() != now.arithmetic_revision)
      return fail(problem, at + "arithmetic_revision",
                  "the study was run by a driveby whose solver rounds differently (arithmetic_revision " +
                      std::to_string(run.revision()) + " in study.json, this build has " +
                      std::to_string(now.arithmetic_revision) + ", driveby_version " +
                      previous.driveby_version.value_or("?") +
                      " then); finish it with that build or run the study anew (nothing was changed)");
    const std::optional<simd::InstructionSet> then = simd::parse(run.instruction_set_name());
    const bool gpu_then = run.device_name() != "cpu";
    if (!then && !gpu_then) continue;
    const bool fused_then = gpu_then || simd::fused_multiply_add(*then);
    if (fused_then == fused_now) continue;
    const std::string how = gpu_then    ? "resume it on the GPU (--device cuda) or on a CPU with AVX2"
                            : !now.gpu ? "set DRIVEBY_SIMD=" + std::string(simd::name(*then)) + " to resume it"
                                       : "resume it on the CPU with DRIVEBY_SIMD=" + std::string(simd::name(*then));
    return fail(problem, at + (gpu_then ? "device" : "instruction_set"),
                "the study was run with " + kernel(gpu_then, then.value_or(now.instruction_set)) +
                    ", this process uses " + kernel(now.gpu, now.instruction_set) + ", which rounds differently (" +
                    (fused_then ? "fused" : "unfused") + " multiply-adds then, " + (fused_now ? "fused" : "unfused") +
                    " now); " + how + " (nothing was changed)");
  }
  return true;
}

}  // namespace driveby::montecarlo
