// run_study_directory (the interface and what it writes: study_run.hpp and
// docs/studies.md). The whole run holds an exclusive flock(2) on DIR, taken
// before anything in it is read or changed: a second writer is refused, and
// the kernel drops the lock when the process dies, however it dies, so
// kill -9 and --resume keep working.
#include "apps/study/study_run.hpp"

#include "apps/common/instruction_set_summary.hpp"
#include "apps/common/csv_table.hpp"
#include "apps/common/directory_lock.hpp"
#include "apps/common/input_error.hpp"
#include "apps/study/novelty_scores.hpp"
#include "apps/config/study_config.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/cluster/study_mpi.hpp"
#include "montecarlo/engine.hpp"
#include "montecarlo/results.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <sys/file.h>
#include <unistd.h>

namespace driveby::app {

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;
namespace cluster = driveby::montecarlo::cluster;

namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};  // the first stop signal received
// Under MPI: the workers print nothing on a signal (rank 0 speaks for the
// job), and rank 0 marks study.json interrupted at the first signal, since
// the launcher may kill every rank a moment later (mpirun: 1 s after it
// forwards SIGTERM; Slurm: KillWait after it).
volatile std::sig_atomic_t g_worker = 0, g_mark_at_first_signal = 0;

// What a second signal writes before quitting at once: study.json saying
// "interrupted", rendered before the run starts because a signal handler may
// only call async-signal-safe functions (open, write, close, rename, _exit).
struct KilledMeta {
  std::string path, tmp, text;
} g_killed;

/// Writes g_killed (async-signal-safe calls only).
void write_killed_meta() {
  if (g_killed.path.empty()) return;
  ::unlink(g_killed.tmp.c_str());  // a planted symlink is removed, never followed
  const int fd = ::open(g_killed.tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd >= 0) {
    const char* p = g_killed.text.data();
    std::size_t left = g_killed.text.size();
    while (left > 0) {
      const ssize_t w = ::write(fd, p, left);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) break;
      p += w;
      left -= static_cast<std::size_t>(w);
    }
    ::close(fd);
    if (left == 0) ::rename(g_killed.tmp.c_str(), g_killed.path.c_str());
  }
}

extern "C" void on_stop_signal(int sig) {
  // Once stderr's reader is gone, every message raises SIGPIPE again: only
  // the first counts, and none is a reason to quit at once.
  if (sig == SIGPIPE && g_signal.load() != 0) return;
  if (g_signal.exchange(sig) != 0) {
    const char msg[] = "\ndriveby study: second signal: quitting at once; study.json says interrupted and --resume "
                       "continues (it drops what the samples file holds past its last whole sample)\n";
    if (!g_worker) {
      [[maybe_unused]] auto n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
    }
    write_killed_meta();
    ::_exit(128 + sig);
  }
  g_stop.store(true);
  if (g_mark_at_first_signal) write_killed_meta();
  if (g_worker || sig == SIGPIPE) return;
  const char msg[] = "\ndriveby study: interrupt: no new samples are scheduled; finishing the samples in flight and "
                     "writing them in order, or ending the scores' training at its next batch (interrupt again to "
                     "quit at once; --resume continues)\n";
  [[maybe_unused]] auto n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
}

/// SIGINT, SIGTERM (what schedulers send), SIGHUP (the terminal closed) and
/// SIGPIPE (stderr piped into a reader that left, as `| head` does) stop the
/// study the same way; the previous handlers come back when the object goes.
class StopSignals {
 public:
  StopSignals() {
    // A process may run several studies (the Python module): a signal that
    // stopped an earlier one must not stop this one.
    g_stop.store(false);
    g_signal.store(0);
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
    // An ignored SIGHUP (nohup) or SIGPIPE (the Python interpreter) stays ignored.
    for (auto [sig, old] : {std::pair{SIGHUP, &old_hup_}, std::pair{SIGPIPE, &old_pipe_}}) {
      sigaction(sig, nullptr, old);
      if (old->sa_handler != SIG_IGN) sigaction(sig, &sa, nullptr);
    }
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  ~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
    sigaction(SIGHUP, &old_hup_, nullptr);
    sigaction(SIGPIPE, &old_pipe_, nullptr);
  }

 private:
  struct sigaction old_int_ {}, old_term_ {}, old_hup_ {}, old_pipe_ {};
};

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

/// The files of `dir` when every one is a temporary a killed run left
/// (`NAME.tmp.PID`, `study.json.killed.PID`), else none.
std::vector<fs::path> leftover_temporaries(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    std::size_t dot = n.rfind('.');
    const bool pid = dot != std::string::npos && dot + 1 < n.size() &&
                     n.find_first_not_of("0123456789", dot + 1) == std::string::npos;
    const std::string stem = pid ? n.substr(0, dot) : std::string();
    const bool temporary = pid && (stem == "study.json.killed" ||
                                   (stem.size() > 4 && stem.compare(stem.size() - 4, 4, ".tmp") == 0));
    if (!temporary || !e.is_regular_file(ec) || e.is_symlink(ec)) return {};
    out.push_back(e.path());
  }
  return out;
}

/// The fields of study.json that --resume reads, type-checked, so that a
/// hand-edited or foreign file is refused naming the field before anything
/// is changed.
void check_resume_fields(const nlohmann::json& j, const fs::path& file) {
  auto bad = [&](const std::string& field, const std::string& want) {
    throw InputError(file.string() + ": --resume: field '" + field + "' must be " + want + " (got " +
                     (field.empty() ? j : j.contains(field) ? j[field] : nlohmann::json()).type_name() +
                     "); not a driveby study.json, nothing was changed");
  };
  if (!j.is_object()) bad("", "an object");
  for (const char* k : {"study_hash", "study_file", "driveby_version", "status"})
    if (j.contains(k) && !j[k].is_string()) bad(k, "a string");
  if (!j.contains("runs")) return;
  if (!j["runs"].is_array()) bad("runs", "an array of objects");
  for (std::size_t i = 0; i < j["runs"].size(); ++i) {
    const auto& r = j["runs"][i];
    const std::string at = "runs[" + std::to_string(i) + "]";
    auto wrong = [&](const std::string& field, const std::string& want, const nlohmann::json& v) {
      throw InputError(file.string() + ": --resume: field '" + at + field + "' must be " + want + " (got " +
                       v.type_name() + "); not a driveby study.json, nothing was changed");
    };
    if (!r.is_object()) wrong("", "an object", r);
    for (const char* k : {"instruction_set", "device"})
      if (r.contains(k) && !r[k].is_string()) wrong(std::string(".") + k, "a string", r[k]);
    if (r.contains("arithmetic_revision") && !r["arithmetic_revision"].is_number_integer())
      wrong(".arithmetic_revision", "an integer", r["arithmetic_revision"]);
  }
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

/// A samples or crossings file could not be written (disk full, a file-size
/// limit): the samples committed before stay valid and --resume continues
/// from them, so study.json says interrupted, and the error is the user's
/// to fix (exit 2), naming the file and errno.
template <class WriteMeta>
[[noreturn]] void fail_on_write_error(const mc::ResultsError& e, nlohmann::json run, const WriteMeta& write_meta,
                                      const std::string& resume) {
  g_mark_at_first_signal = 0;
  run["finished"] = now_utc();
  run["error"] = e.what();
  std::string meta_note = "study.json says interrupted";
  try {
    write_meta("interrupted", run);
  } catch (const std::exception& m) {
    meta_note = std::string("study.json could not be updated either (") + m.what() + ")";
  }
  throw InputError(std::string(e.what()) + "; " + meta_note + "; once there is room, `" + resume + "` continues");
}

std::string duration_text(double s) {
  char buf[64];
  if (s < 60) std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
  return buf;
}

/// study.json's "scores": the resolved [scores] and what the engine keeps.
nlohmann::json scores_meta(const StudyConfig& cfg) {
  nlohmann::json j = cfg.resolved["scores"];
  const mc::Study& st = cfg.study;
  if (!st.scores.enabled()) return j;
  j["columns"] = nlohmann::json::array();
  for (mc::ScoreKind k : st.scores.kinds) j["columns"].push_back(mc::to_string(k));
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

mc::EngineOptions engine_options(const mc::Study& st, vtbi::Device device, bool keep_features, int threads,
                                 std::size_t lanes, std::uint64_t first) {
  mc::EngineOptions eo;
  eo.threads = threads;
  eo.lanes = lanes;
  eo.device = device;
  eo.keep_features = keep_features;
  eo.first = first;
  eo.stop = &g_stop;
  if (st.scores.enabled()) eo.learner = novelty_learner();
  if (st.scores.has(mc::ScoreKind::joint)) eo.joint_learner = joint_learner();
  return eo;
}

/// The study run of one process, or of rank 0 of an MPI job (co: the other
/// ranks compute chunks too, rank 0 alone writes).
StudyRunOutcome run_in_directory(const StudyRunRequest& a, cluster::Coordinator* co, int ranks) {
  const StudyConfig cfg = a.document ? load_study_config(*a.document, a.config) : load_study_config(a.config);
  const StudyDevice device = study_device(cfg, a.device, a.lanes);  // a missing GPU fails before anything is written
  const mc::Study& st = cfg.study;
  const std::size_t lanes = device.lanes;
  if (co) co->greet(hello_of(cfg, lanes));
  const fs::path out = a.out;
  const mc::SamplesOutput output = resolve_output(cfg, a.format);
  const fs::path study_json = out / "study.json", scenarios_csv = out / "scenarios.csv";
  const fs::path samples_file = out / mc::samples_file_name(output.format);
  std::error_code ec;
  const bool exists = fs::exists(out, ec);
  if (exists && !fs::is_directory(out, ec)) throw InputError(out.string() + ": --out must be a directory");
  const std::string nothing_to_resume = out.string() + ": --resume: there is no study here to continue (the "
                                                       "directory is missing or empty); run without --resume to start "
                                                       "it (nothing was changed)";
  if (a.resume && !exists) throw InputError(nothing_to_resume);
  fs::create_directories(out, ec);
  if (ec) throw InputError(out.string() + ": cannot create the output directory: " + ec.message());
  const DirectoryLock lock(out, "another driveby study is writing to this directory (it holds the lock, an exclusive "
                                "flock on the directory); wait for it to end or choose another --out (nothing was "
                                "changed)");
  const std::vector<fs::path> leftovers = leftover_temporaries(out);
  const bool empty = fs::is_empty(out, ec) || !leftovers.empty();
  if (a.resume && empty) throw InputError(nothing_to_resume);
  // Only the temporaries of a run killed before its first study.json: no
  // study yet. This process holds the lock, so none of them is being written.
  for (const fs::path& p : leftovers) fs::remove(p, ec);

  nlohmann::json previous = nlohmann::json::object();
  mc::ResumeScan scan;
  if (!empty) {
    if (!a.resume)
      throw InputError(out.string() + ": the output directory is not empty; pass --resume to continue the study "
                                      "there, or choose another --out (nothing was changed)");
    if (!fs::exists(study_json))
      throw InputError(out.string() + ": --resume: no study.json, so this is not a study's output directory "
                                      "(nothing was changed)");
    try {
      std::ifstream in(study_json);
      previous = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
      throw InputError(study_json.string() + ": --resume: not a driveby study.json (" + e.what() + "); nothing was changed");
    }
    check_resume_fields(previous, study_json);
    const std::string theirs = previous.value("study_hash", "");
    if (theirs != cfg.hash)
      throw InputError(out.string() + ": --resume: the directory holds another study (study_hash " + theirs + " from " +
                       previous.value("study_file", std::string("?")) + ", this study " + a.config + " has " + cfg.hash +
                       "); refusing to touch its results");
    // AVX2, AVX-512 and the GPU's lane step round alike (all fuse their
    // multiply-adds); SSE2 does not: a study must not mix the two
    // arithmetics in one samples.csv. A run's device is "cpu" or the GPU's
    // name (study.json runs[].device); on a GPU the host's instruction set
    // does not compute the crossings.
    const simd::InstructionSet now = simd::active();
    const bool gpu_now = device.device == vtbi::Device::cuda;
    const bool fused_now = gpu_now || simd::fused_multiply_add(now);
    auto kernel = [](bool gpu, simd::InstructionSet isa) {
      return gpu ? std::string("the GPU's lane step") : "the " + std::string(simd::name(isa)) + " lane kernel";
    };
    const std::string kernel_now = kernel(gpu_now, now);
    for (const auto& run : previous.value("runs", nlohmann::json::array())) {
      // Runs recorded before the revision was, were made with revision 1.
      const int revision_then = run.value("arithmetic_revision", 1);
      if (revision_then != vtbi::FastCrossingBatch::kArithmeticRevision)
        throw InputError(out.string() + ": --resume: the study was run by a driveby whose solver rounds differently (" +
                         "arithmetic_revision " + std::to_string(revision_then) + " in study.json, this build has " +
                         std::to_string(vtbi::FastCrossingBatch::kArithmeticRevision) + ", driveby_version " +
                         previous.value("driveby_version", std::string("?")) + " then); finish it with that " +
                         "build or run the study anew (nothing was changed)");
      const std::optional<simd::InstructionSet> then = simd::parse(run.value("instruction_set", std::string("sse2")));
      const bool gpu_then = run.value("device", std::string("cpu")) != "cpu";
      if (!then && !gpu_then) continue;
      const bool fused_then = gpu_then || simd::fused_multiply_add(*then);
      if (fused_then == fused_now) continue;
      const std::string kernel_then = kernel(gpu_then, then.value_or(now));
      const std::string how = gpu_then   ? "resume it on the GPU (--device cuda) or on a CPU with AVX2"
                              : !gpu_now ? "set DRIVEBY_SIMD=" + std::string(simd::name(*then)) + " to resume it"
                                         : "resume it on the CPU with DRIVEBY_SIMD=" + std::string(simd::name(*then));
      throw InputError(out.string() + ": --resume: the study was run with " + kernel_then + ", this process uses " +
                       kernel_now + ", which rounds differently (" + (fused_then ? "fused" : "unfused") +
                       " multiply-adds then, " + (fused_now ? "fused" : "unfused") + " now); " + how +
                       " (nothing was changed)");
    }
    const fs::path other = out / mc::samples_file_name(output.format == mc::SamplesFormat::csv ? mc::SamplesFormat::hdf5
                                                                                                : mc::SamplesFormat::csv);
    if (fs::exists(other))
      throw InputError(out.string() + ": --resume: the study was written as " + other.filename().string() +
                       ", this run asks for " + samples_file.filename().string() + " (output.format = \"" +
                       mc::to_string(output.format) + "\" or --format); resume it in its own format (nothing was "
                       "changed)");
    if (!fs::exists(samples_file)) {
      std::uint64_t recorded = 0;  // samples earlier runs say they wrote
      for (const auto& run : previous.value("runs", nlohmann::json::array()))
        for (const char* k : {"next_sample", "resumed_at_sample"})
          if (run.contains(k) && run[k].is_number_unsigned()) recorded = std::max(recorded, run[k].get<std::uint64_t>());
      if (recorded > 0)
        throw InputError(out.string() + ": --resume: study.json records " + std::to_string(recorded) +
                         " samples written, but " + samples_file.filename().string() + " is missing; restore it, or " +
                         "run the study anew in an empty directory (nothing was changed)");
    } else {
      try {
        scan = mc::scan_samples(samples_file, st, output);
      } catch (const std::exception& e) {
        throw InputError(std::string("--resume: ") + e.what() + "; nothing was changed");
      }
    }
  }
  const std::uint64_t total = mc::total_samples(st);
  const int threads = resolved_threads(a);

  nlohmann::json meta;
  meta["driveby_version"] = DRIVEBY_VERSION;
  meta["study_file"] = a.config;
  meta["study_hash"] = cfg.hash;
  meta["study"] = cfg.resolved;
  meta["seed"] = st.seed;
  meta["scenarios"] = mc::scenarios(st).size();
  meta["samples_per_scenario"] = st.samples;
  meta["samples_total"] = total;
  meta["frames"] = st.features.frames;
  meta["feature_variants"] = nlohmann::json::array();
  for (const auto& v : mc::feature_variants(st)) meta["feature_variants"].push_back(v.name);
  meta["assessment"] = cfg.resolved["assessment"];
  if (cfg.resolved.contains("scores")) meta["scores"] = scores_meta(cfg);
  meta["reference"] = {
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
      {"noise", std::any_of(cfg.study.variants.begin(), cfg.study.variants.end(),
                            [](const mc::FeatureVariant& v) { return v.noise_pairing == mc::NoisePairing::identical; })
                    ? "identical in the variants with noise_pairing = identical: test crossing k reuses the noise of "
                      "reference crossing k mod reference_crossings (not physical); otherwise independent"
                    : "independent: every crossing has its own measurement-noise stream"}};
  meta["variability"] = {{"speed_jitter_kmh", st.speed_jitter_kmh.describe()},
                         {"payload", st.payload.describe()},
                         {"bridge_stiffness", st.stiffness.describe()}};
  meta["streams"] = "Philox4x64-10, key (seed, purpose), counter (scenario, sample, substream << 32 | crossing, block); substream 0 = "
                    "reference, 1 = test; baseline references: scenario = speed_index * track_classes + track_index, "
                    "sample = 18446744073709551615; see docs/studies.md";
  meta["outputs"] = {samples_file.filename().string(), "scenarios.csv", "crossings.csv", "study.json"};
  meta["output"] = {{"format", mc::to_string(output.format)},
                    {"features", output.features},
                    {"chunk_rows", output.chunk_rows}};
  nlohmann::json runs = previous.value("runs", nlohmann::json::array());
  nlohmann::json this_run = {{"started", now_utc()},
                             {"ranks", ranks},
                             {"threads", threads},
                             {"lanes", lanes},
                             {"device", device.name},
                             {"simd_width", vtbi::FastCrossingBatch::simd_width()},
                             {"instruction_set", std::string(simd::name(simd::active()))},
                             {"arithmetic_revision", vtbi::FastCrossingBatch::kArithmeticRevision},
                             {"resumed_at_sample", scan.samples_done}};
  auto render_meta = [&](const std::string& status, const nlohmann::json& run) {
    nlohmann::json m = meta;
    nlohmann::json r = runs;
    r.push_back(run);
    m["runs"] = r;
    m["status"] = status;
    return m.dump(2) + "\n";
  };
  auto write_meta = [&](const std::string& status, const nlohmann::json& run) {
    write_text_atomically(study_json, render_meta(status, run));
  };
  {
    nlohmann::json killed = this_run;
    // Past the last whole sample: a partial row of samples.csv, rows of samples.h5 beyond rows_committed.
    killed["finished"] = co ? "stopped by a signal; if the launcher then killed the ranks, the samples file may hold "
                              "part of a sample past the last whole one, which --resume drops"
                            : "killed by a second signal; the samples file may hold part of a sample past the last "
                              "whole one, which --resume drops";
    g_mark_at_first_signal = co != nullptr;
    g_killed = {study_json.string(), study_json.string() + ".killed." + std::to_string(::getpid()),
                render_meta("interrupted", killed)};
  }
  // From here on a signal leaves study.json saying "interrupted", never "running".
  const StopSignals signals;
  write_meta("running", this_run);
  write_text_atomically(scenarios_csv, mc::scenarios_csv(st));

  // The samples file: cut back to its complete samples (resume) or started afresh.
  if (scan.valid_bytes > 0 && scan.valid_bytes != scan.file_bytes)
    std::fprintf(stderr, "driveby study: resume: dropping %ju bytes of an unfinished sample at the end of %s\n",
                 scan.file_bytes - scan.valid_bytes, samples_file.c_str());
  if (scan.file_rows > scan.rows)
    std::fprintf(stderr, "driveby study: resume: dropping %ju rows past the last complete sample of %s\n",
                 scan.file_rows - scan.rows, samples_file.c_str());
  std::unique_ptr<mc::SamplesWriter> writer;
  try {
    writer = mc::open_samples_writer(samples_file, st, output, scan);
  } catch (const mc::ResultsError& e) {
    throw InputError(e.what());
  }
  const fs::path crossings_csv = out / "crossings.csv";
  mc::write_crossings_head(crossings_csv, st, scan.samples_done);
  std::optional<mc::CrossingsWriter> crossings;
  try {
    crossings.emplace(crossings_csv, st);
  } catch (const mc::ResultsError& e) {
    throw InputError(e.what());
  }

  if (scan.samples_done > 0)
    std::fprintf(stderr, "driveby study: resuming %s at sample %ju of %ju\n", out.c_str(), scan.samples_done, total);
  if (!a.quiet)
    std::fprintf(stderr, "driveby study: %zu scenarios x %ju samples = %ju samples, %d threads, %zu lanes, %s\n",
                 mc::scenarios(st).size(), st.samples, total, threads, lanes, instruction_set_summary().c_str());

  if (!a.quiet && st.scores.enabled() && scan.samples_done < total)
    std::fprintf(stderr, "driveby study: first %ju training crossings per (speed, track class) for the scores\n",
                 st.scores.training_crossings);
  mc::EngineOptions eo = engine_options(st, device.device, output.features, threads, lanes, scan.samples_done);
  if (const char* s = std::getenv("DRIVEBY_STUDY_STOP_AFTER")) eo.stop_after = std::strtoull(s, nullptr, 10);
  const bool tty = isatty(STDERR_FILENO);
  auto last = std::make_shared<double>(-1e9);
  eo.progress = [tty, last, quiet = a.quiet, hook = a.progress,
                 isa = std::string(simd::name(simd::active()))](const mc::Progress& p) {
      if (hook) hook(p);
      if (quiet || (!tty && p.elapsed - *last < 5.0 && p.done < p.total)) return;
      *last = p.elapsed;
      const double rate = p.elapsed > 0 ? double(p.crossings) / p.elapsed : 0.0;
      const double srate = p.elapsed > 0 ? double(p.done_this_run) / p.elapsed : 0.0;
      const double eta = srate > 0 ? double(p.total - p.done) / srate : 0.0;
      std::fprintf(stderr, "%sstudy: %ju/%ju samples (%5.1f%%), %.2f crossings/s (%s), %s elapsed, ETA %s%s",
                   tty ? "\r" : "", p.done, p.total, 100.0 * double(p.done) / double(std::max<std::uint64_t>(p.total, 1)),
                   rate, isa.c_str(), duration_text(p.elapsed).c_str(), duration_text(eta).c_str(), tty ? "   " : "\n");
    };

  std::string first_failure;  // why the first failed sample failed, for a study whose samples all fail
  // A failed write (disk full) stops the study like a signal rather than
  // unwinding through the engine while its threads still run crossings; the
  // files end at the last whole commit (or a partial row, which resume drops).
  std::optional<mc::ResultsError> write_error;
  const mc::SampleSink sink = [&](std::span<const mc::SampleResult> rs) {
    if (write_error) return;
    for (const auto& r : rs)
      if (first_failure.empty()) first_failure = failure_of(r);
    try {
      writer->append(rs);
      crossings->append(rs);
    } catch (const mc::ResultsError& e) {
      write_error.emplace(e);
      g_stop.store(true);
    }
  };
  if (a.progress) {
    mc::Progress start;
    start.done = scan.samples_done;
    start.total = total;
    a.progress(start);
  }
  mc::EngineSummary sum;
  try {
    sum = co ? co->run(st, eo, sink, &g_stop) : mc::run_study(st, eo, sink);
  } catch (...) {
    // The engine stopped at the exception and committed nothing after it:
    // the files end at a whole sample (or a partial row, which resume
    // drops), so the study can continue; the exception goes on to the CLI.
    g_mark_at_first_signal = 0;
    this_run["finished"] = now_utc();
    try {
      throw;
    } catch (const std::exception& e) {
      this_run["error"] = e.what();
    } catch (...) {
      this_run["error"] = "an exception that is not a std::exception";
    }
    try {
      write_meta("interrupted", this_run);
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
  if (write_error) fail_on_write_error(*write_error, this_run, write_meta, resume_command(a));
  if (tty && !a.quiet) std::fputc('\n', stderr);

  this_run["wall_seconds"] = sum.wall_seconds;
  this_run["samples"] = sum.committed;
  this_run["crossings"] = sum.crossings;
  this_run["crossings_per_second"] = sum.wall_seconds > 0 ? double(sum.crossings) / sum.wall_seconds : 0.0;
  this_run["structures_factorised"] = sum.structures_factorised;
  this_run["failed_samples"] = sum.failures;
  this_run["peak_rss_kib"] = co ? co->peak_rss_kib() : std::vector<long>{cluster::peak_rss_kib()};
  if (co)
    this_run["rank0"] = {{"received_bytes", co->stats().received_bytes},
                         {"received_samples", co->stats().received_samples},
                         {"commit_seconds", co->stats().commit_seconds}};
  if (st.scores.enabled()) {
    this_run["training_crossings"] = sum.training_crossings;
    this_run["training_seconds"] = sum.training_seconds;
    this_run["scoring_seconds"] = sum.scoring_seconds;
    if (!sum.training_failures.empty()) this_run["training_failures"] = sum.training_failures;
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
    this_run["gates"] = {{"test_crossings", tests.crossings},
                         {"test_kept", tests.kept},
                         {"training_crossings", tr},
                         {"training_kept", tr_kept}};
    if (!a.quiet)
      std::fprintf(stderr, "driveby study: the gates kept %ju of %ju test crossings (%.1f %%)%s\n", tests.kept,
                   tests.crossings, tests.crossings ? 100.0 * double(tests.kept) / double(tests.crossings) : 0.0,
                   tr ? (", " + std::to_string(tr_kept) + " of " + std::to_string(tr) + " training crossings").c_str()
                      : "");
  }
  this_run["finished"] = now_utc();
  this_run["next_sample"] = sum.next;
  const bool complete = sum.next >= total;
  g_mark_at_first_signal = 0;  // the final study.json follows
  // Scores that could not be learned: the study has no result for what it
  // asks, and the engine ran no sample (docs/novelty.md).
  if (!sum.training_failures.empty()) {
    write_meta("failed", this_run);
    std::string why;
    for (const std::string& w : sum.training_failures) why += "\n  " + w;
    throw InputError(a.config + ": [scores]: " + std::to_string(sum.training_failures.size()) +
                     " of the detectors could not be learned, so no sample was run (study.json says status 'failed', "
                     "runs[].training_failures); change [scores] (kinds, training_crossings) or what makes the training "
                     "crossings differ ([features] noise, [variability]), or drop [scores]:" + why);
  }
  // Which samples failed (ok = 0), the earlier runs' included: a study whose
  // every sample failed, or a resumed run whose every sample failed, ends
  // `failed`; some failed samples among ok ones end `complete` with a
  // warning (docs/studies.md, "Failed samples").
  const std::uint64_t failed_total = scan.samples_failed + sum.failures;
  const bool all_failed = complete && failed_total == total;
  const bool run_failed = complete && !all_failed && scan.samples_done > 0 && sum.committed > 0 &&
                          sum.failures == sum.committed;
  write_meta(all_failed || run_failed ? "failed" : (complete ? "complete" : "interrupted"), this_run);
  if (all_failed)
    throw InputError(a.config + ": every one of the " + std::to_string(total) + " samples failed (ok = 0 in " +
                     samples_file.string() + (scan.samples_done > 0
                                                  ? ", " + std::to_string(scan.samples_done) + " of them in earlier runs"
                                                  : std::string()) +
                     "; study.json says status 'failed')" +
                     (first_failure.empty() ? std::string() : "; the first of this run: " + first_failure));
  if (run_failed)
    throw InputError(a.config + ": every one of the " + std::to_string(sum.committed) + " samples this run computed (" +
                     std::to_string(scan.samples_done) + " to " + std::to_string(total - 1) + ") failed, while " +
                     std::to_string(scan.samples_done - scan.samples_failed) + " of the " +
                     std::to_string(scan.samples_done) + " samples of the earlier runs are ok (ok = 0 in " +
                     samples_file.string() + "; study.json says status 'failed'; analyze reads the samples with a "
                     "warning); a machine, build or device that fails every crossing is the likely cause; the first: " +
                     first_failure);
  if (failed_total > 0)
    std::fprintf(stderr, "driveby study: warning: %ju of the %ju samples failed (ok = 0 in %s)\n", failed_total,
                 complete ? total : sum.next, samples_file.c_str());
  if (!complete) {
    std::fprintf(stderr,
                 "driveby study: interrupted after %ju of %ju samples (all written in order to %s); continue with "
                 "`%s`\n",
                 sum.next, total, samples_file.c_str(), resume_command(a).c_str());
    const int sig = g_signal.load();
    return {sig != 0 ? 128 + sig : 130, false, sum};
  }
  if (!a.quiet)
    std::fprintf(stderr, "driveby study: %ju samples, %ju crossings in %s (%.2f crossings/s); wrote %s\n", sum.committed,
                 sum.crossings, duration_text(sum.wall_seconds).c_str(),
                 sum.wall_seconds > 0 ? double(sum.crossings) / sum.wall_seconds : 0.0, out.c_str());
  return {0, true, sum};
}

/// A worker rank: loads the study, tells rank 0 what it runs, and computes
/// the chunks of rank 0's plan. It touches no file.
StudyRunOutcome run_worker(const StudyRunRequest& a, const cluster::World& world) {
  g_worker = 1;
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
  const mc::EngineSummary sum = worker.run(cfg->study, eo, &g_stop);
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
