// run_study_directory (the interface and what it writes: study_run.hpp and
// docs/studies.md), as five stages, each a function below with what it
// takes and gives: prepare the directory (study_directory.hpp: lock,
// signals, temporaries) -> check what is there to resume (study_resume.hpp)
// -> record the study (study.json, scenarios.csv) -> run the engine (or the
// MPI driver) into the samples files -> finish (study.json's status, the
// summary). study.json itself is montecarlo's (montecarlo/study_json.hpp);
// this file decides what goes in it and when it is written.
#include "apps/study/study_run.hpp"

#include "apps/common/csv_table.hpp"
#include "apps/common/input_error.hpp"
#include "apps/common/instruction_set_summary.hpp"
#include "apps/config/study_config.hpp"
#include "apps/study/novelty_scores.hpp"
#include "apps/study/study_directory.hpp"
#include "apps/study/study_resume.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/cluster/study_mpi.hpp"
#include "montecarlo/engine.hpp"
#include "montecarlo/results.hpp"
#include "montecarlo/study_json.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <unistd.h>

namespace driveby::app {

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;
namespace cluster = driveby::montecarlo::cluster;

namespace {

/// Why a sample failed ("" when it did not): its own message or its first failed assessment's.
std::string failure_of(const mc::SampleResult& r) {
  if (r.ok) return {};
  for (const auto& x : r.assessments)
    if (!x.ok && r.message.empty()) return x.message;
  return r.message.empty() ? std::string("(no message)") : r.message;
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

/// `text` as one word of a POSIX shell command line (single-quoted when it
/// holds anything but plain path characters).
std::string shell_word(const std::string& text) {
  if (!text.empty() &&
      text.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-./=+:,@%") ==
          std::string::npos)
    return text;
  std::string q = "'";
  for (char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// The command that continues this study, ready to paste into a shell.
std::string resume_command(const StudyRunRequest& a) {
  return "driveby study " + shell_word(a.config) + " --out " + shell_word(a.out) + " --resume" +
         (a.format.empty() ? "" : " --format " + a.format);
}

std::string duration_text(double s) {
  char buf[64];
  if (s < 60) std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
  return buf;
}

/// study.json's "scores": the resolved [scores] and what the engine keeps (its columns: score_columns).
nlohmann::json scores_meta(const StudyConfig& cfg) {
  nlohmann::json j = cfg.resolved["scores"];
  const mc::Study& st = cfg.study;
  if (!st.scores.enabled()) return j;
  j["training"] =
      std::to_string(st.scores.training_crossings) +
      " healthy crossings per (speed, track class), drawn like test crossings from the stream purpose 'training' "
      "(scenario = speed_index * track_classes + track_index); at n crossings per assessment the training vectors are "
      "the means of disjoint groups of n (N / n vectors); the detectors are learned per frame (docs/novelty.md)";
  j["covariates"] = "regressed: mean speed (km/h) and mean measured payload (payload + payload_error_sd x N(0, 1)) "
                    "of the assessment's crossings";
  if (st.scores.has(mc::ScoreKind::joint))
    j["joint"] = "one model per (feature, speed, track class) learned on every kept training crossing on its own: "
                 "the F x K coefficients regressed on the monomials of speed and measured payload up to joint_order, "
                 "the n residuals of an assessment averaged and scored against the residual covariance / n; one "
                 "number per assessment, written in every frame (docs/novelty.md)";
  return j;
}


int resolved_threads(const StudyRunRequest& a) {
  return a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

/// What a rank's numbers depend on, for the other ranks to compare.
cluster::Hello hello_of(const StudyConfig& cfg, std::size_t lanes) {
  return {"", DRIVEBY_VERSION, std::string(simd::name(simd::active())), lanes, cfg.hash};
}

mc::EngineOptions engine_options(const mc::Study& st, vtbi::Device device, bool keep_crossing_mfcc, int threads,
                                 std::size_t lanes, std::uint64_t first) {
  mc::EngineOptions eo;
  eo.threads = threads;
  eo.lanes = lanes;
  eo.device = device;
  eo.keep_crossing_mfcc = keep_crossing_mfcc;
  eo.first = first;
  eo.stop = &stop_requested();
  if (st.scores.enabled()) eo.learner = novelty_learner();
  if (st.scores.has(mc::ScoreKind::joint)) eo.joint_learner = joint_learner();
  return eo;
}

/// What every stage reads: the study, where it computes and where its samples go.
struct StudyPlan {
  StudyConfig cfg;
  StudyDevice device;
  mc::SamplesOutput output;
  cluster::Coordinator* co = nullptr;  ///< rank 0 of an MPI job: the other ranks compute chunks too
  int ranks = 1, threads = 1;
  std::uint64_t total = 0;  ///< samples of the whole study
};

/// study.json while the run lasts: the fields fixed for the run (the earlier
/// runs among them) and this run's entry, rewritten whole at every change.
struct StudyJson {
  fs::path path;
  mc::StudyRecord fixed;
  mc::StudyRunRecord run;
  std::string text(const std::string& status, const mc::StudyRunRecord& entry) const {
    mc::StudyRecord r = fixed;
    r.runs.push_back(entry);
    r.status = status;
    return mc::study_json_text(r);
  }
  void write(const std::string& status, const mc::StudyRunRecord& entry) const {
    write_text_atomically(path, text(status, entry));
  }
  void write(const std::string& status) const { write(status, run); }
};

/// A samples or crossings file could not be written (disk full, a file-size
/// limit): the samples committed before stay valid and --resume continues
/// from them, so study.json says interrupted, and the error is the user's
/// to fix (exit 2), naming the file and errno.
[[noreturn]] void fail_on_write_error(const mc::ResultsError& e, mc::StudyRunRecord run, const StudyJson& meta,
                                      const std::string& resume) {
  mark_interrupted_at_first_signal(false);
  run.finished = now_utc();
  run.error = e.what();
  std::string meta_note = "study.json says interrupted";
  try {
    meta.write("interrupted", run);
  } catch (const std::exception& m) {
    meta_note = std::string("study.json could not be updated either (") + m.what() + ")";
  }
  throw InputError(std::string(e.what()) + "; " + meta_note + "; once there is room, `" + resume + "` continues");
}

/// Stage 3a: study.json's record of this study (what is fixed for the run)
/// and this run's first entry; a second signal from here on writes it as
/// interrupted (armed here, before the signal handlers are installed).
StudyJson record_study(const StudyRunRequest& a, const StudyPlan& p, const StudyDirectory& dir,
                       const ResumePoint& resume) {
  const StudyConfig& cfg = p.cfg;
  const mc::Study& st = cfg.study;
  StudyJson meta;
  meta.path = dir.study_json;
  mc::StudyRecord& m = meta.fixed;
  m.driveby_version = DRIVEBY_VERSION;
  m.study_file = a.config;
  m.study_hash = cfg.hash;
  m.study = cfg.resolved;
  m.seed = st.seed;
  m.scenarios = mc::scenarios(st).size();
  m.samples_per_scenario = st.samples;
  m.samples_total = p.total;
  m.frames = st.features.frames;
  m.feature_variants.emplace();
  for (const auto& v : mc::feature_variants(st)) m.feature_variants->push_back(v.name);
  m.damage_cases.emplace();
  for (const mc::DamageCase& d : st.damage) m.damage_cases->push_back({d.name, d.random()});
  m.assessment = cfg.resolved["assessment"];
  if (cfg.resolved.contains("scores")) {
    m.scores = scores_meta(cfg);
    if (st.scores.enabled()) {
      m.score_columns.emplace();
      for (mc::ScoreKind k : st.scores.kinds) m.score_columns->push_back(mc::to_string(k));
    }
  }
  m.reference = nlohmann::json{
      {"mode", st.reference == mc::ReferenceMode::baseline ? "baseline" : "fresh"},
      {"description", st.reference == mc::ReferenceMode::baseline
                          ? "one healthy crossing per (speed, track class) at nominal speed, payload and EI, shared by "
                            "every sample of those scenarios"
                          : "a new healthy crossing per sample"},
      {"track_profile", st.share_profile ? "shared: the test crossing rides on the reference's profile"
                                         : "independent: the test crossing draws its own profile"},
      {"operating_conditions",
       st.reference == mc::ReferenceMode::baseline
           ? "reference at nominal conditions; test drawn per sample"
           : (st.share_conditions ? "shared: the reference takes the test's speed, payload and EI draws"
                                  : "independent: reference and test draw their own speed, payload and EI")},
      {"noise", std::any_of(st.variants.begin(), st.variants.end(),
                            [](const mc::FeatureVariant& v) { return v.noise_pairing == mc::NoisePairing::identical; })
                    ? "identical in the variants with noise_pairing = identical: test crossing k reuses the noise of "
                      "reference crossing k mod reference_crossings (not physical); otherwise independent"
                    : "independent: every crossing has its own measurement-noise stream"}};
  m.variability = nlohmann::json{{"speed_jitter_kmh", st.speed_jitter_kmh.describe()},
                                 {"payload", st.payload.describe()},
                                 {"bridge_stiffness", st.stiffness.describe()}};
  m.streams = "Philox4x64-10, key (seed, purpose), counter (scenario, sample, substream << 32 | crossing, block); "
              "substream 0 = reference, 1 = test; baseline references: scenario = speed_index * track_classes + "
              "track_index, sample = 18446744073709551615; see docs/studies.md";
  m.outputs = {dir.samples_file.filename().string(), "scenarios.csv", "crossings.csv", "study.json"};
  m.output = mc::OutputRecord{mc::to_string(p.output.format), p.output.features, p.output.chunk_rows};
  m.samples_file = mc::SamplesFileRecord{p.output.format, dir.samples_file.filename().string()};
  m.runs = resume.previous.runs;

  mc::StudyRunRecord& run = meta.run;
  run.started = now_utc();
  run.ranks = p.ranks;
  run.threads = p.threads;
  run.lanes = p.device.lanes;
  run.device = p.device.name;
  run.simd_width = vtbi::FastCrossingBatch::simd_width();
  run.instruction_set = std::string(simd::name(simd::active()));
  run.arithmetic_revision = vtbi::FastCrossingBatch::kArithmeticRevision;
  run.resumed_at_sample = resume.scan.samples_done;

  mc::StudyRunRecord killed = run;
  // Past the last whole sample: a partial row of samples.csv, rows of samples.h5 beyond rows_committed.
  killed.finished = p.co ? "stopped by a signal; if the launcher then killed the ranks, the samples file may hold "
                           "part of a sample past the last whole one, which --resume drops"
                         : "killed by a second signal; the samples file may hold part of a sample past the last "
                           "whole one, which --resume drops";
  mark_interrupted_at_first_signal(p.co != nullptr);
  arm_killed_study_json(dir.study_json, meta.text("interrupted", killed));
  return meta;
}

/// Stage 3b (under the stop signals): study.json says running, scenarios.csv is written.
void write_record(const StudyJson& meta, const StudyDirectory& dir, const mc::Study& st) {
  meta.write("running");
  write_text_atomically(dir.scenarios_csv, mc::scenarios_csv(st));
}

/// What the engine's run gave.
struct EngineRun {
  mc::EngineSummary sum;
  std::string first_failure;  ///< why the first failed sample failed, for a study whose samples all fail
};

/// Stage 4: the samples files cut back to their complete samples (resume) or
/// started afresh, and the engine (or the MPI driver) run into them. An
/// exception of the engine leaves study.json interrupted and goes on; a
/// failed write throws InputError (fail_on_write_error).
EngineRun run_engine(const StudyRunRequest& a, const StudyPlan& p, const StudyDirectory& dir,
                     const mc::ResumeScan& scan, StudyJson& meta) {
  const mc::Study& st = p.cfg.study;
  const fs::path& samples_file = dir.samples_file;
  if (scan.valid_bytes > 0 && scan.valid_bytes != scan.file_bytes)
    std::fprintf(stderr, "driveby study: resume: dropping %ju bytes of an unfinished sample at the end of %s\n",
                 scan.file_bytes - scan.valid_bytes, samples_file.c_str());
  if (scan.file_rows > scan.rows)
    std::fprintf(stderr, "driveby study: resume: dropping %ju rows past the last complete sample of %s\n",
                 scan.file_rows - scan.rows, samples_file.c_str());
  std::unique_ptr<mc::SamplesWriter> writer;
  try {
    writer = mc::open_samples_writer(samples_file, st, p.output, scan);
  } catch (const mc::ResultsError& e) {
    throw InputError(e.what());
  }
  const fs::path crossings_csv = dir.out / "crossings.csv";
  mc::write_crossings_head(crossings_csv, st, scan.samples_done);
  std::optional<mc::CrossingsWriter> crossings;
  try {
    crossings.emplace(crossings_csv, st);
  } catch (const mc::ResultsError& e) {
    throw InputError(e.what());
  }

  if (scan.samples_done > 0)
    std::fprintf(stderr, "driveby study: resuming %s at sample %ju of %ju\n", dir.out.c_str(), scan.samples_done,
                 p.total);
  if (!a.quiet)
    std::fprintf(stderr, "driveby study: %zu scenarios x %ju samples = %ju samples, %d threads, %zu lanes, %s\n",
                 mc::scenarios(st).size(), st.samples, p.total, p.threads, p.device.lanes,
                 instruction_set_summary().c_str());

  if (!a.quiet && st.scores.enabled() && scan.samples_done < p.total)
    std::fprintf(stderr, "driveby study: first %ju training crossings per (speed, track class) for the scores\n",
                 st.scores.training_crossings);
  mc::EngineOptions eo =
      engine_options(st, p.device.device, p.output.features, p.threads, p.device.lanes, scan.samples_done);
  if (const char* s = std::getenv("DRIVEBY_STUDY_STOP_AFTER")) eo.stop_after = std::strtoull(s, nullptr, 10);
  const bool tty = isatty(STDERR_FILENO);
  auto last = std::make_shared<double>(-1e9);
  eo.progress = [tty, last, quiet = a.quiet, hook = a.progress,
                 isa = std::string(simd::name(simd::active()))](const mc::Progress& pr) {
    if (hook) hook(pr);
    if (quiet || (!tty && pr.elapsed - *last < 5.0 && pr.done < pr.total)) return;
    *last = pr.elapsed;
    const double rate = pr.elapsed > 0 ? double(pr.crossings) / pr.elapsed : 0.0;
    const double srate = pr.elapsed > 0 ? double(pr.done_this_run) / pr.elapsed : 0.0;
    const double eta = srate > 0 ? double(pr.total - pr.done) / srate : 0.0;
    std::fprintf(stderr, "%sstudy: %ju/%ju samples (%5.1f%%), %.2f crossings/s (%s), %s elapsed, ETA %s%s",
                 tty ? "\r" : "", pr.done, pr.total,
                 100.0 * double(pr.done) / double(std::max<std::uint64_t>(pr.total, 1)), rate, isa.c_str(),
                 duration_text(pr.elapsed).c_str(), duration_text(eta).c_str(), tty ? "   " : "\n");
  };

  EngineRun out;
  // A failed write (disk full) stops the study like a signal rather than
  // unwinding through the engine while its threads still run crossings; the
  // files end at the last whole commit (or a partial row, which resume drops).
  std::optional<mc::ResultsError> write_error;
  const mc::SampleSink sink = [&](std::span<const mc::SampleResult> rs) {
    if (write_error) return;
    for (const auto& r : rs)
      if (out.first_failure.empty()) out.first_failure = failure_of(r);
    try {
      writer->append(rs);
      crossings->append(rs);
    } catch (const mc::ResultsError& e) {
      write_error.emplace(e);
      stop_requested().store(true);
    }
  };
  if (a.progress) {
    mc::Progress start;
    start.done = scan.samples_done;
    start.total = p.total;
    a.progress(start);
  }
  try {
    out.sum = p.co ? p.co->run(st, eo, sink, &stop_requested()) : mc::run_study(st, eo, sink);
  } catch (...) {
    // The engine stopped at the exception and committed nothing after it:
    // the files end at a whole sample (or a partial row, which resume
    // drops), so the study can continue; the exception goes on to the CLI.
    mark_interrupted_at_first_signal(false);
    meta.run.finished = now_utc();
    try {
      throw;
    } catch (const std::exception& e) {
      meta.run.error = e.what();
    } catch (...) {
      meta.run.error = "an exception that is not a std::exception";
    }
    try {
      meta.write("interrupted");
    } catch (const std::exception&) {  // the engine's exception is the one to report
    }
    throw;
  }
  try {
    if (!write_error) writer->close();
    if (!write_error) crossings->close();
  } catch (const mc::ResultsError& e) {
    write_error.emplace(e);
  }
  if (write_error) fail_on_write_error(*write_error, meta.run, meta, resume_command(a));
  if (tty && !a.quiet) std::fputc('\n', stderr);
  return out;
}

/// Stage 5: this run's counts into study.json with the study's status, and
/// the summary; the outcome (or InputError for a study with no result).
StudyRunOutcome finish_run(const StudyRunRequest& a, const StudyPlan& p, const StudyDirectory& dir,
                           const mc::ResumeScan& scan, StudyJson& meta, const EngineRun& engine) {
  const mc::Study& st = p.cfg.study;
  const mc::EngineSummary& sum = engine.sum;
  const std::uint64_t total = p.total;
  const fs::path& samples_file = dir.samples_file;
  mc::StudyRunRecord& run = meta.run;
  run.wall_seconds = sum.wall_seconds;
  run.samples = sum.committed;
  run.crossings = sum.crossings;
  run.crossings_per_second = sum.wall_seconds > 0 ? double(sum.crossings) / sum.wall_seconds : 0.0;
  run.structures_factorised = sum.structures_factorised;
  run.failed_samples = sum.failures;
  const std::vector<long> rss = p.co ? p.co->peak_rss_kib() : std::vector<long>{cluster::peak_rss_kib()};
  run.peak_rss_kib = std::vector<std::int64_t>(rss.begin(), rss.end());
  if (p.co)
    run.rank0 = mc::Rank0Record{p.co->stats().received_bytes, p.co->stats().received_samples,
                                p.co->stats().commit_seconds};
  if (st.scores.enabled()) {
    run.training_crossings = sum.training_crossings;
    run.training_seconds = sum.training_seconds;
    run.scoring_seconds = sum.scoring_seconds;
    if (!sum.training_failures.empty()) run.training_failures = sum.training_failures;
  }
  if (st.assessment.gated()) {
    // From the crossings' drawn conditions alone (the same on every rank).
    std::uint64_t tr = 0, tr_kept = 0;
    if (st.scores.enabled())
      for (std::size_t sv = 0; sv < st.speeds_kmh.size(); ++sv)
        for (std::size_t tc = 0; tc < st.track_classes.size(); ++tc) {
          tr += st.scores.training_crossings;
          tr_kept += mc::training_kept(st, sv, tc);
        }
    const mc::GateCount tests = mc::test_kept(st, scan.samples_done, sum.next);
    run.gates = mc::GateCountsRecord{tests.crossings, tests.kept, tr, tr_kept};
    if (!a.quiet)
      std::fprintf(stderr, "driveby study: the gates kept %ju of %ju test crossings (%.1f %%)%s\n", tests.kept,
                   tests.crossings, tests.crossings ? 100.0 * double(tests.kept) / double(tests.crossings) : 0.0,
                   tr ? (", " + std::to_string(tr_kept) + " of " + std::to_string(tr) + " training crossings").c_str()
                      : "");
  }
  run.finished = now_utc();
  run.next_sample = sum.next;
  const bool complete = sum.next >= total;
  mark_interrupted_at_first_signal(false);  // the final study.json follows
  // Scores that could not be learned: the study has no result for what it
  // asks, and the engine ran no sample (docs/novelty.md).
  if (!sum.training_failures.empty()) {
    meta.write("failed");
    std::string why;
    for (const std::string& w : sum.training_failures) why += "\n  " + w;
    throw InputError(a.config + ": [scores]: " + std::to_string(sum.training_failures.size()) +
                     " of the detectors could not be learned, so no sample was run (study.json says status 'failed', "
                     "runs[].training_failures); change [scores] (kinds, training_crossings) or what makes the training "
                     "crossings differ ([features] noise, [variability]), or drop [scores]:" + why);
  }
  // Which samples failed (ok = 0), the earlier runs' included: a study whose
  // every sample failed ends `failed`; some failed samples among ok ones end
  // `complete` with a warning, however the study was cut into runs, so that
  // the status, like the samples, does not depend on where it was resumed
  // (docs/studies.md, "Failed samples"). A resumed run whose own samples all
  // failed gets a warning of its own: a machine, build or device that fails
  // every crossing is the likely cause.
  const std::uint64_t failed_total = scan.samples_failed + sum.failures;
  const bool all_failed = complete && failed_total == total;
  const bool run_failed = !all_failed && scan.samples_done > 0 && sum.committed > 0 && sum.failures == sum.committed;
  meta.write(all_failed ? "failed" : (complete ? "complete" : "interrupted"));
  const std::string& first_failure = engine.first_failure;
  if (all_failed)
    throw InputError(a.config + ": every one of the " + std::to_string(total) + " samples failed (ok = 0 in " +
                     samples_file.string() + (scan.samples_done > 0
                                                  ? ", " + std::to_string(scan.samples_done) + " of them in earlier runs"
                                                  : std::string()) +
                     "; study.json says status 'failed')" +
                     (first_failure.empty() ? std::string() : "; the first of this run: " + first_failure));
  if (run_failed)
    std::fprintf(stderr,
                 "driveby study: warning: every one of the %ju samples this run computed (%ju to %ju) failed, while "
                 "%ju of the %ju samples of the earlier runs are ok (ok = 0 in %s); a machine, build or device that "
                 "fails every crossing is the likely cause; the first: %s\n",
                 sum.committed, scan.samples_done, scan.samples_done + sum.committed - 1,
                 scan.samples_done - scan.samples_failed, scan.samples_done, samples_file.c_str(),
                 first_failure.c_str());
  if (failed_total > 0)
    std::fprintf(stderr, "driveby study: warning: %ju of the %ju samples failed (ok = 0 in %s)\n", failed_total,
                 complete ? total : sum.next, samples_file.c_str());
  if (!complete) {
    std::fprintf(stderr,
                 "driveby study: interrupted after %ju of %ju samples (all written in order to %s); continue with "
                 "`%s`\n",
                 sum.next, total, samples_file.c_str(), resume_command(a).c_str());
    const int sig = stop_signal();
    return {sig != 0 ? 128 + sig : 130, false, sum};
  }
  if (!a.quiet)
    std::fprintf(stderr, "driveby study: %ju samples, %ju crossings in %s (%.2f crossings/s); wrote %s\n", sum.committed,
                 sum.crossings, duration_text(sum.wall_seconds).c_str(),
                 sum.wall_seconds > 0 ? double(sum.crossings) / sum.wall_seconds : 0.0, dir.out.c_str());
  return {0, true, sum};
}

/// The study run of one process, or of rank 0 of an MPI job (co: the other
/// ranks compute chunks too, rank 0 alone writes): the five stages in order.
StudyRunOutcome run_in_directory(const StudyRunRequest& a, cluster::Coordinator* co, int ranks) {
  StudyPlan p{a.document ? load_study_config(*a.document, a.config) : load_study_config(a.config), {}, {}, co, ranks};
  p.device = study_device(p.cfg, a.device, a.lanes);  // a missing GPU fails before anything is written
  if (co) co->greet(hello_of(p.cfg, p.device.lanes));
  p.output = resolve_output(p.cfg, a.format);
  p.total = mc::total_samples(p.cfg.study);
  p.threads = resolved_threads(a);

  const StudyDirectory dir = prepare_directory(a, mc::samples_file_name(p.output.format));
  const ResumePoint resume = check_resume(dir, p.cfg, p.device, p.output, a.config);
  StudyJson meta = record_study(a, p, dir, resume);
  // From here on a signal leaves study.json saying "interrupted", never "running".
  const StopSignals signals;
  write_record(meta, dir, p.cfg.study);
  const EngineRun engine = run_engine(a, p, dir, resume.scan, meta);
  return finish_run(a, p, dir, resume.scan, meta, engine);
}

/// A worker rank: loads the study, tells rank 0 what it runs, and computes
/// the chunks of rank 0's plan. It touches no file.
StudyRunOutcome run_worker(const StudyRunRequest& a, const cluster::World& world) {
  act_as_worker();
  cluster::Worker worker(world);
  std::optional<StudyConfig> cfg;
  std::optional<StudyDevice> device;
  cluster::Hello hello;
  try {
    cfg.emplace(a.document ? load_study_config(*a.document, a.config) : load_study_config(a.config));
    device.emplace(study_device(*cfg, a.device, a.lanes));
    hello = hello_of(*cfg, device->lanes);
  } catch (const std::exception& e) {
    hello.error = e.what();
  }
  worker.greet(hello);
  const cluster::Plan plan = worker.plan();
  if (plan.refused) return {2, false, {}};  // rank 0 said why
  // Rank 0 refused the study (the plan above) unless the output options were good.
  mc::EngineOptions eo = engine_options(cfg->study, device->device, resolve_output(*cfg, a.format).features,
                                        resolved_threads(a), plan.lanes, plan.first);
  eo.stop_after = plan.stop_after;
  const StopSignals signals;
  const mc::EngineSummary sum = worker.run(cfg->study, eo, &stop_requested());
  const int code = worker.finish();
  return {code, code == 0, sum};
}

}  // namespace

StudyRunOutcome run_study_directory(const StudyRunRequest& a) {
  const cluster::World world = cluster::world();
  if (!world.distributed()) return run_in_directory(a, nullptr, 1);
  if (world.rank != 0) return run_worker(a, world);
  cluster::Coordinator co(world);
  try {
    const StudyRunOutcome outcome = run_in_directory(a, &co, world.size);
    co.finish(outcome.exit_code);
    return outcome;
  } catch (const InputError&) {
    co.refuse(2);
    throw;
  } catch (const std::invalid_argument&) {
    co.refuse(2);
    throw;
  } catch (...) {
    co.refuse(1);
    throw;
  }
}

}  // namespace driveby::app
