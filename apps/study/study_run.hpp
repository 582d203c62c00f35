#pragma once
// Running a Monte Carlo study into its output directory (docs/studies.md):
// the one implementation behind `driveby study` and every other front end.
// It writes DIR/study.json first (the resolved study and its hash: what
// --resume checks), DIR/scenarios.csv, and streams the sample rows in sample
// order as samples finish; study.json is rewritten at the end with the
// status and timing. The run holds an exclusive flock(2) on DIR for its
// whole life, and SIGINT / SIGTERM stop it cleanly (the samples in flight
// are finished and written; a second signal quits at once).
#include "montecarlo/engine.hpp"

#include <toml.hpp>

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

namespace driveby::app {

struct StudyRunRequest {
  std::string config;     ///< the study file (TOML), or the name that stands for `document` in messages
  /// A study already parsed (Python's dict configs): read instead of the
  /// file, by the same reader (on every MPI rank).
  std::shared_ptr<const toml::value> document;
  std::string out;        ///< output directory: empty or missing, or the study's own with resume
  int threads = 0;        ///< 0: every core
  std::size_t lanes = 0;  ///< 0: [study] lanes, else the device's default (study_config.hpp: study_device)
  std::string device;     ///< "cpu" or "cuda"; empty: [study] device
  bool resume = false;    ///< continue the study in `out` (checked to be the same study)
  bool quiet = false;     ///< no progress lines on stderr
  std::string format;     ///< "csv" or "hdf5": overrides [output] format; empty = the file's
  /// Called once before the first crossing (done = the samples already
  /// written), then after every commit, on the committing thread, besides
  /// the progress line. If it throws, the study stops there (nothing is
  /// committed after it), study.json says interrupted and the exception
  /// reaches the caller of run_study_directory.
  std::function<void(const montecarlo::Progress&)> progress;
};

struct StudyRunOutcome {
  /// 0: complete; 128 + signal (130 without one): interrupted, resumable.
  int exit_code = 0;
  bool complete = false;
  montecarlo::EngineSummary summary;
};

/// Runs (or resumes) the study. Bad input (the study file, a foreign or
/// locked directory, ...) throws InputError before anything is changed.
StudyRunOutcome run_study_directory(const StudyRunRequest& request);

}  // namespace driveby::app
