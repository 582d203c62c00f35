#include "apps/study/study_directory.hpp"

#include "apps/common/input_error.hpp"
#include "apps/study/study_run.hpp"

#include <cerrno>
#include <csignal>
#include <fcntl.h>
#include <unistd.h>
#include <utility>
#include <vector>

namespace driveby::app {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};  // the first stop signal received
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

}  // namespace

std::atomic<bool>& stop_requested() { return g_stop; }
int stop_signal() { return g_signal.load(); }
void act_as_worker() { g_worker = 1; }
void mark_interrupted_at_first_signal(bool on) { g_mark_at_first_signal = on; }

void arm_killed_study_json(const fs::path& study_json, std::string text) {
  g_killed = {study_json.string(), study_json.string() + ".killed." + std::to_string(::getpid()), std::move(text)};
}

struct StopSignals::Saved {
  struct sigaction old_int {}, old_term {}, old_hup {}, old_pipe {};
};

StopSignals::StopSignals() : saved_(std::make_unique<Saved>()) {
  // A process may run several studies (the Python module): a signal that
  // stopped an earlier one must not stop this one.
  g_stop.store(false);
  g_signal.store(0);
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &saved_->old_int);
  sigaction(SIGTERM, &sa, &saved_->old_term);
  // An ignored SIGHUP (nohup) or SIGPIPE (the Python interpreter) stays ignored.
  for (auto [sig, old] : {std::pair{SIGHUP, &saved_->old_hup}, std::pair{SIGPIPE, &saved_->old_pipe}}) {
    sigaction(sig, nullptr, old);
    if (old->sa_handler != SIG_IGN) sigaction(sig, &sa, nullptr);
  }
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &saved_->old_int, nullptr);
  sigaction(SIGTERM, &saved_->old_term, nullptr);
  sigaction(SIGHUP, &saved_->old_hup, nullptr);
  sigaction(SIGPIPE, &saved_->old_pipe, nullptr);
}

StudyDirectory prepare_directory(const StudyRunRequest& a, const std::string& samples_file) {
  StudyDirectory d;
  d.out = a.out;
  d.study_json = d.out / "study.json";
  d.scenarios_csv = d.out / "scenarios.csv";
  d.samples_file = d.out / samples_file;
  const fs::path& out = d.out;
  std::error_code ec;
  const bool exists = fs::exists(out, ec);
  if (exists && !fs::is_directory(out, ec)) throw InputError(out.string() + ": --out must be a directory");
  const std::string nothing_to_resume = out.string() + ": --resume: there is no study here to continue (the "
                                                       "directory is missing or empty); run without --resume to start "
                                                       "it (nothing was changed)";
  if (a.resume && !exists) throw InputError(nothing_to_resume);
  fs::create_directories(out, ec);
  if (ec) throw InputError(out.string() + ": cannot create the output directory: " + ec.message());
  d.lock = std::make_unique<DirectoryLock>(
      out, "another driveby study is writing to this directory (it holds the lock, an exclusive flock on the "
           "directory); wait for it to end or choose another --out (nothing was changed)");
  const std::vector<fs::path> leftovers = leftover_temporaries(out);
  d.empty = fs::is_empty(out, ec) || !leftovers.empty();
  if (a.resume && d.empty) throw InputError(nothing_to_resume);
  // Only the temporaries of a run killed before its first study.json: no
  // study yet. This process holds the lock, so none of them is being written.
  for (const fs::path& p : leftovers) fs::remove(p, ec);
  if (!d.empty && !a.resume)
    throw InputError(out.string() + ": the output directory is not empty; pass --resume to continue the study "
                                    "there, or choose another --out (nothing was changed)");
  return d;
}

}  // namespace driveby::app
