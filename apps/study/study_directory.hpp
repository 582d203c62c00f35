#pragma once
// The output directory of a study run (study_run.cpp's first stage): made or
// checked empty, locked (an exclusive flock(2) on the directory, taken before
// anything in it is read or changed, dropped by the kernel however the
// process dies), cleared of the temporaries of a run killed before its first
// study.json; and the stop signals, whose handlers may only call
// async-signal-safe functions, so what a second signal writes is rendered
// before the run starts (arm_killed_study_json).
#include "apps/common/directory_lock.hpp"

#include <atomic>
#include <filesystem>
#include <memory>
#include <string>

namespace driveby::app {

struct StudyRunRequest;

/// Set by the first stop signal; the engine polls it (EngineOptions::stop).
std::atomic<bool>& stop_requested();
/// The first stop signal received, 0 for none.
int stop_signal();
/// This process is an MPI worker: it prints nothing on a signal (rank 0 speaks for the job).
void act_as_worker();
/// Under MPI rank 0 marks study.json interrupted at the first signal, since
/// the launcher may kill every rank a moment later (mpirun: 1 s after it
/// forwards SIGTERM; Slurm: KillWait after it). Off before the final study.json.
void mark_interrupted_at_first_signal(bool on);
/// What a second signal (or, with the above, the first) writes to `study_json`
/// before quitting at once: `text`, through a temporary named after the pid.
void arm_killed_study_json(const std::filesystem::path& study_json, std::string text);

/// SIGINT, SIGTERM (what schedulers send), SIGHUP (the terminal closed) and
/// SIGPIPE (stderr piped into a reader that left, as `| head` does) stop the
/// study the same way; the previous handlers come back when the object goes.
class StopSignals {
 public:
  StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  ~StopSignals();

 private:
  struct Saved;
  std::unique_ptr<Saved> saved_;
};

/// The output directory, prepared: it exists, this process holds its lock,
/// and `empty` says whether a study is there to resume.
struct StudyDirectory {
  std::filesystem::path out, study_json, scenarios_csv, samples_file;
  bool empty = true;
  std::unique_ptr<DirectoryLock> lock;
};

/// Makes or checks `request.out` (samples_file: the name the samples go to),
/// or throws InputError before anything is changed: not a directory, a
/// --resume with nothing to resume, or another process holding the lock.
StudyDirectory prepare_directory(const StudyRunRequest& request, const std::string& samples_file);

}  // namespace driveby::app
