// study.json written by the previous version (without damage_cases and
// samples_file, which the reader then infers): `driveby study --resume`
// continues it to the bytes of an uninterrupted run and records the fields,
// and `driveby analyze` gives the same tables as for the study.json that
// records them (the random damage tables depend on which case is random).
#include "cli_harness.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// One car on the bare bridge: a healthy case, a fixed one and a random one.
const char* kStudy =
    "[study]\nseed = 5\nsamples = 4\n"
    "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
    "[[grid.damage]]\nname = \"healthy\"\n"
    "[[grid.damage]]\nname = \"d20\"\n[[grid.damage.regions]]\nposition = 20.0\nlength = 1.2\nseverity = 0.2\n"
    "[[grid.damage]]\nname = \"drawn\"\n[[grid.damage.regions]]\n"
    "position = { distribution = \"uniform\", min = 4.5, max = 40.5 }\nlength = 1.2\n"
    "severity = { distribution = \"uniform\", min = 0.05, max = 0.30 }\n"
    "[features]\nnoise = 0.02\nframes = 12\n"
    "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";

class CliStudyJson : public driveby::test::ScratchDirTest {
 protected:
  CliStudyJson() : ScratchDirTest("study_json_") {}
  CommandResult study(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("study " + args + " --quiet --threads 2", dir_, env);
  }
  CommandResult analyze(const fs::path& d, const fs::path& out) {
    return driveby::test::run_driveby(
        "analyze " + d.string() + " --no-figures --bootstrap 0 --out " + out.string(), dir_);
  }
  /// study.json as the previous version wrote it: the same less the two fields.
  static nlohmann::json make_old(const fs::path& d) {
    nlohmann::json j = nlohmann::json::parse(slurp(d / "study.json"));
    EXPECT_TRUE(j.contains("damage_cases") && j.contains("samples_file")) << j.dump();
    j.erase("damage_cases");
    j.erase("samples_file");
    std::ofstream(d / "study.json", std::ios::trunc) << j.dump(2) << "\n";
    return j;
  }
};

}  // namespace

TEST_F(CliStudyJson, StudyJsonRecordsWhichCasesAreRandomAndWhereTheSamplesAre) {
  const fs::path cfg = write("s.toml", kStudy), a = dir_ / "a";
  ASSERT_EQ(study(cfg.string() + " --out " + a.string() + " --format hdf5").code, 0);
  const nlohmann::json j = nlohmann::json::parse(slurp(a / "study.json"));
  EXPECT_EQ(j["damage_cases"], nlohmann::json::parse(R"([{"name": "healthy", "random": false},
      {"name": "d20", "random": false}, {"name": "drawn", "random": true}])"));
  EXPECT_EQ(j["samples_file"], nlohmann::json::parse(R"({"format": "hdf5", "name": "samples.h5"})"));
}

TEST_F(CliStudyJson, AStudyJsonWithoutTheNewFieldsIsResumedAndAnalysedAsBefore) {
  const fs::path cfg = write("s.toml", kStudy), whole = dir_ / "whole", cut = dir_ / "cut";
  ASSERT_EQ(study(cfg.string() + " --out " + whole.string()).code, 0);
  ASSERT_EQ(study(cfg.string() + " --out " + cut.string(), "DRIVEBY_STUDY_STOP_AFTER=5").code, 130);
  make_old(cut);
  const CommandResult r = study(cfg.string() + " --out " + cut.string() + " --resume");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(cut / "samples.csv"), slurp(whole / "samples.csv"));
  const nlohmann::json now = nlohmann::json::parse(slurp(cut / "study.json")),
                       then = nlohmann::json::parse(slurp(whole / "study.json"));
  EXPECT_EQ(now["damage_cases"], then["damage_cases"]);
  EXPECT_EQ(now["samples_file"], then["samples_file"]);
  EXPECT_EQ(now["runs"].size(), 2u);

  // analyze: the study.json that records the fields and the one that does not.
  ASSERT_EQ(analyze(whole, dir_ / "new").code, 0);
  make_old(whole);
  const CommandResult old = analyze(whole, dir_ / "old");
  ASSERT_EQ(old.code, 0) << old.err;
  std::size_t compared = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "new")) {
    if (e.path().extension() != ".csv") continue;
    EXPECT_EQ(slurp(dir_ / "old" / e.path().filename()), slurp(e.path())) << e.path().filename();
    ++compared;
  }
  // The tables of a random case exist only when the reader knows it is one.
  EXPECT_TRUE(fs::exists(dir_ / "new" / "pod_severity.csv")) << "the random damage tables must be compared";
  EXPECT_TRUE(fs::exists(dir_ / "old" / "pod_severity.csv"));
  EXPECT_GT(compared, 12u);
}
