// run_study_directory when the engine throws (here: the progress hook, which
// runs in the engine's committing stage, as a Python callback may raise):
// the exception reaches the caller, study.json says interrupted (never
// running), and --resume finishes the study as if nothing had happened.
#include "apps/study/study_run.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace driveby;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class StudyRunExceptions : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("driveby_study_run_exceptions_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "s.toml")
        << "[study]\nseed = 5\nsamples = 12\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
           "[[grid.damage]]\nname = \"healthy\"\n[[grid.damage]]\nname = \"d25\"\n"
           "regions = [{ position = 22.5, severity = 0.25 }]\n"
           "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
           "[features]\nnoise = 0.02\nframes = 6\n[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
  }
  void TearDown() override { fs::remove_all(dir_); }
  app::StudyRunRequest request(const std::string& name) const {
    app::StudyRunRequest r;
    r.config = (dir_ / "s.toml").string();
    r.out = (dir_ / name).string();
    r.threads = 2;
    r.lanes = 1;  // many chunks: the other thread is integrating when the hook throws
    r.quiet = true;
    return r;
  }
  fs::path dir_;
};

}  // namespace

TEST_F(StudyRunExceptions, AnEngineExceptionLeavesTheStudyInterruptedAndResumable) {
  app::StudyRunRequest r = request("s");
  int calls = 0;
  r.progress = [&](const montecarlo::Progress&) {
    if (++calls == 4) throw std::runtime_error("hook broke");  // the start, then after each commit
  };
  try {
    app::run_study_directory(r);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "hook broke");
  }
  const auto meta = nlohmann::json::parse(slurp(dir_ / "s" / "study.json"));
  EXPECT_EQ(meta["status"], "interrupted");
  EXPECT_EQ(meta["runs"].back().value("error", ""), "hook broke");

  r.progress = nullptr;
  r.resume = true;
  EXPECT_EQ(app::run_study_directory(r).exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "s" / "study.json"))["status"], "complete");
  EXPECT_EQ(app::run_study_directory(request("whole")).exit_code, 0);
  EXPECT_TRUE(slurp(dir_ / "s" / "samples.csv") == slurp(dir_ / "whole" / "samples.csv")) << "the resumed study differs";
}
