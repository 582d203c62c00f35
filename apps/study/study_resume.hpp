#pragma once
// The resume check of a study run (study_run.cpp's second stage): the
// directory's study.json read by montecarlo's one reader
// (montecarlo/study_json.hpp), checked to be this study computed with this
// arithmetic (montecarlo::resumable), its samples file in the format this run
// writes and present when study.json says samples were written, and scanned
// back to its last whole sample. Every refusal is an InputError naming the
// field or file, before anything is changed.
#include "apps/config/study_config.hpp"
#include "apps/study/study_directory.hpp"
#include "montecarlo/results.hpp"
#include "montecarlo/study_json.hpp"

#include <string>

namespace driveby::app {

/// What the earlier runs left: their study.json and the samples to keep.
struct ResumePoint {
  montecarlo::StudyRecord previous;  ///< empty for a fresh directory
  montecarlo::ResumeScan scan;
};

/// A fresh directory gives an empty ResumePoint; a study's gives its record
/// and scan, or a refusal. `config`: the study file's name, for messages.
ResumePoint check_resume(const StudyDirectory& dir, const StudyConfig& cfg, const StudyDevice& device,
                         const montecarlo::SamplesOutput& output, const std::string& config);

}  // namespace driveby::app
