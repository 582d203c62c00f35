#include "apps/study/study_resume.hpp"

#include "apps/common/input_error.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"

#include <filesystem>
#include <fstream>

namespace driveby::app {

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;

ResumePoint check_resume(const StudyDirectory& dir, const StudyConfig& cfg, const StudyDevice& device,
                         const mc::SamplesOutput& output, const std::string& config) {
  ResumePoint point;
  if (dir.empty) return point;
  const fs::path& out = dir.out;
  if (!fs::exists(dir.study_json))
    throw InputError(out.string() + ": --resume: no study.json, so this is not a study's output directory "
                                    "(nothing was changed)");
  nlohmann::json document;
  try {
    std::ifstream in(dir.study_json);
    document = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(dir.study_json.string() + ": --resume: not a driveby study.json (" + e.what() +
                     "); nothing was changed");
  }
  // A hand-edited or foreign file is refused naming the field before anything is changed.
  Problem problem;
  if (!mc::read_study_record(document, out, &point.previous, &problem))
    throw InputError(dir.study_json.string() + ": --resume: field '" + problem.key + "' " + problem.what +
                     "; not a driveby study.json, nothing was changed");
  const mc::ResumingRun now{cfg.hash, config, vtbi::FastCrossingBatch::kArithmeticRevision, simd::active(),
                            device.device == vtbi::Device::cuda};
  if (!mc::resumable(point.previous, now, &problem)) throw InputError(out.string() + ": --resume: " + problem.what);

  const fs::path other = out / mc::samples_file_name(output.format == mc::SamplesFormat::csv ? mc::SamplesFormat::hdf5
                                                                                              : mc::SamplesFormat::csv);
  if (fs::exists(other))
    throw InputError(out.string() + ": --resume: the study was written as " + other.filename().string() +
                     ", this run asks for " + dir.samples_file.filename().string() + " (output.format = \"" +
                     mc::to_string(output.format) + "\" or --format); resume it in its own format (nothing was "
                     "changed)");
  if (!fs::exists(dir.samples_file)) {
    if (const std::uint64_t recorded = point.previous.samples_recorded(); recorded > 0)
      throw InputError(out.string() + ": --resume: study.json records " + std::to_string(recorded) +
                       " samples written, but " + dir.samples_file.filename().string() + " is missing; restore it, " +
                       "or run the study anew in an empty directory (nothing was changed)");
  } else {
    try {
      point.scan = mc::scan_samples(dir.samples_file, cfg.study, output);
    } catch (const std::exception& e) {
      throw InputError(std::string("--resume: ") + e.what() + "; nothing was changed");
    }
  }
  return point;
}

}  // namespace driveby::app
