// `driveby` and DRIVEBY_SIMD: every instruction set the CPU has gives
// byte-identical samples.csv across threads, lanes and resume; AVX2 and
// AVX-512 give the same bytes; a resume that would mix fused and unfused
// arithmetic is refused; an unknown or unsupported set stops with exit 2.
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"

#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace fs = std::filesystem;
namespace simd = driveby::simd;
using driveby::test::CommandResult;
using driveby::test::slurp;

namespace {

/// One car on the bare bridge, healthy and 25 %, with speed and payload
/// variability: 10 samples.
const char* kStudy =
    "[study]\nseed = 11\nsamples = 5\n"
    "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
    "[[grid.damage]]\nname = \"healthy\"\n"
    "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 22.5, severity = 0.25 }]\n"
    "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
    "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
    "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";

class InstructionSets : public driveby::test::ScratchDirTest {
 protected:
  InstructionSets() : ScratchDirTest("isa_") {}
  CommandResult study(const std::string& isa, const std::string& out, const std::string& opts,
                      const std::string& env = "") {
    return driveby::test::run_driveby("study " + cfg_.string() + " --out " + (dir_ / out).string() + " " + opts +
                                          " --quiet",
                                      dir_, "DRIVEBY_SIMD=" + isa + " " + env);
  }
  std::string samples(const std::string& isa, const std::string& out, const std::string& opts) {
    const CommandResult r = study(isa, out, opts);
    EXPECT_EQ(r.code, 0) << r.err;
    return slurp(dir_ / out / "samples.csv");
  }
  void SetUp() override {
    ScratchDirTest::SetUp();
    cfg_ = write("s.toml", kStudy);
  }
  fs::path cfg_;
};

}  // namespace

TEST_F(InstructionSets, EachGivesTheSameBytesForAnyThreadsLanesAndResume) {
  std::string fused;  // the bytes of the first fused set
  for (simd::InstructionSet set : {simd::InstructionSet::sse2, simd::InstructionSet::avx2, simd::InstructionSet::avx512}) {
    if (!simd::supported(set)) continue;
    const std::string isa(simd::name(set));
    const std::string a = samples(isa, isa + "_a", "--threads 1 --lanes 1");
    const std::string b = samples(isa, isa + "_b", "--threads 2 --lanes 8");
    const std::string c = samples(isa, isa + "_c", "--threads 2 --lanes 3");
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a, b) << isa;
    EXPECT_EQ(a, c) << isa;
    const auto j = nlohmann::json::parse(slurp(dir_ / (isa + "_a") / "study.json"));
    EXPECT_EQ(j["runs"][0]["instruction_set"], isa);
    // Interrupted after 3 samples, resumed with other lanes.
    EXPECT_EQ(study(isa, isa + "_cut", "--threads 2", "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
    const CommandResult r = study(isa, isa + "_cut", "--resume --threads 1 --lanes 4");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(slurp(dir_ / (isa + "_cut") / "samples.csv"), a) << isa << " resumed";
    if (simd::fused_multiply_add(set)) {
      if (fused.empty()) fused = a;
      else EXPECT_EQ(a, fused) << isa << " must round like the other fused set";
    }
  }
}

TEST_F(InstructionSets, ResumeThatWouldMixRoundingsIsRefused) {
  const simd::InstructionSet wide = simd::widest_supported();
  if (!simd::fused_multiply_add(wide)) GTEST_SKIP() << "no fused set on this CPU";
  ASSERT_EQ(study("sse2", "cut", "--threads 2", "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  const std::string before = slurp(dir_ / "cut" / "samples.csv");
  const CommandResult r = study(std::string(simd::name(wide)), "cut", "--resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("DRIVEBY_SIMD=sse2"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(dir_ / "cut" / "samples.csv"), before);
  EXPECT_EQ(study("sse2", "cut", "--resume").code, 0);
}

TEST_F(InstructionSets, ResumeOfAStudyBegunWithAnotherArithmeticRevisionIsRefused) {
  // A build whose solver rounds differently (another order of summation)
  // must not append to a study an older build began: study.json of a run
  // before the revision was recorded has no arithmetic_revision (1).
  const std::string isa(simd::name(simd::widest_supported()));
  ASSERT_EQ(study(isa, "cut", "--threads 2", "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  nlohmann::json j = nlohmann::json::parse(slurp(dir_ / "cut" / "study.json"));
  ASSERT_EQ(j["runs"][0]["arithmetic_revision"], driveby::vtbi::FastCrossingBatch::kArithmeticRevision);
  j["runs"][0].erase("arithmetic_revision");
  write("cut/study.json", j.dump(2));
  const std::string before = slurp(dir_ / "cut" / "samples.csv");
  const CommandResult r = study(isa, "cut", "--resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("arithmetic_revision 1"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(dir_ / "cut" / "samples.csv"), before);
  j["runs"][0]["arithmetic_revision"] = driveby::vtbi::FastCrossingBatch::kArithmeticRevision;
  write("cut/study.json", j.dump(2));
  EXPECT_EQ(study(isa, "cut", "--resume").code, 0);
}

TEST_F(InstructionSets, ARunOnTheGpuCountsAsFusedWhateverTheHostsSet) {
  // study.json names a GPU run by its device (its instruction_set is the
  // host's, which computed nothing); the GPU's lane step fuses like AVX2 and
  // AVX-512. A run recorded with the host at sse2 on a GPU is resumed by a
  // fused CPU kernel and refused to sse2.
  const simd::InstructionSet wide = simd::widest_supported();
  if (!simd::fused_multiply_add(wide)) GTEST_SKIP() << "no fused set on this CPU";
  const std::string isa(simd::name(wide));
  ASSERT_EQ(study(isa, "cut", "--threads 2", "DRIVEBY_STUDY_STOP_AFTER=3").code, 130);
  nlohmann::json j = nlohmann::json::parse(slurp(dir_ / "cut" / "study.json"));
  j["runs"][0]["device"] = "NVIDIA H100 80GB HBM3";
  j["runs"][0]["instruction_set"] = "sse2";
  write("cut/study.json", j.dump(2));
  const std::string before = slurp(dir_ / "cut" / "samples.csv");
  const CommandResult refused = study("sse2", "cut", "--resume");
  EXPECT_EQ(refused.code, 2) << refused.err;
  EXPECT_NE(refused.err.find("the GPU's lane step"), std::string::npos) << refused.err;
  EXPECT_EQ(slurp(dir_ / "cut" / "samples.csv"), before);
  const CommandResult r = study(isa, "cut", "--resume");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(dir_ / "cut" / "samples.csv"), samples(isa, "whole", "--threads 1"));
}

TEST_F(InstructionSets, UnknownOrMissingSetStopsBeforeAnythingIsWritten) {
  for (const std::string& bad : {std::string("avx1024"), std::string("")}) {
    if (bad.empty()) {
      bool all = true;
      for (simd::InstructionSet set : {simd::InstructionSet::avx2, simd::InstructionSet::avx512})
        if (!simd::supported(set)) all = false;
      if (all) continue;  // every set runs here: nothing is missing
    }
    const CommandResult r = study(bad.empty() ? "avx512" : bad, "out", "");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("DRIVEBY_SIMD="), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "out"));
  }
  const CommandResult sim = driveby::test::run_driveby("simulate " + cfg_.string() + " --out " + (dir_ / "sim").string(), dir_, "DRIVEBY_SIMD=avx1024");
  EXPECT_EQ(sim.code, 2) << sim.err;
  EXPECT_NE(sim.err.find("allowed: sse2, avx2, avx512"), std::string::npos) << sim.err;
  EXPECT_FALSE(fs::exists(dir_ / "sim"));
}

TEST_F(InstructionSets, VersionNamesTheKernelInUse) {
  const CommandResult r = driveby::test::run_driveby("--version", dir_, "DRIVEBY_SIMD=sse2");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("in use: sse2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("widest this CPU runs: " + std::string(simd::name(simd::widest_supported()))),
            std::string::npos)
      << r.out;
}
