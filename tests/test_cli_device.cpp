// `--device` / `[study] device` / `[simulation] device`: without a GPU (or
// without the CUDA backend in this build) a cuda run stops with exit 2, a
// message naming the key, and nothing written; the device a run used is
// recorded. The refusals are skipped where a GPU is present.
#include "cli_harness.hpp"
#include "kernels/cuda/crossing_batch.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

std::string tiny_study(const std::string& study_extra = "") {
  return "[study]\nseed = 7\nsamples = 2\n" + study_extra +
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
}

std::string quick_simulation(const std::string& simulation_extra) {
  return "[simulation]\nduration = 0.05\n" + simulation_extra +
         "[vehicle]\nmodel = \"moving_force\"\nspeed_kmh = 144\n[track]\nmodel = \"none\"\n[bridge]\nspan = 45\nmesh = 0.6\n";
}

class CliDevice : public driveby::test::StudyCliTest {
 protected:
  CliDevice() : StudyCliTest("cli_device_") {}
  void SetUp() override {
    StudyCliTest::SetUp();
    gpu_ = driveby::vtbi::cuda::available(&why_);
  }
  bool gpu_ = false;
  std::string why_;
};

}  // namespace

TEST_F(CliDevice, StudyDeviceCudaWithoutAGpuIsRefusedBeforeAnythingIsWritten) {
  if (gpu_) GTEST_SKIP() << "a GPU is present";
  driveby::test::expect_study_refused(dir_, tiny_study("device = \"cuda\"\n"), "study.device", why_);
}

TEST_F(CliDevice, DeviceOptionCudaWithoutAGpuIsRefusedBeforeAnythingIsWritten) {
  if (gpu_) GTEST_SKIP() << "a GPU is present";
  const fs::path cfg = write("s.toml", tiny_study());
  const CommandResult r = run(cfg.string() + " --out " + (dir_ / "out").string() + " --device cuda");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--device cuda"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(why_), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(CliDevice, UnknownDeviceIsRefused) {
  driveby::test::expect_study_refused(dir_, tiny_study("device = \"gpu\"\n"), "study.device", "cuda");
  const fs::path cfg = write("s.toml", tiny_study());
  const CommandResult r = run(cfg.string() + " --out " + (dir_ / "out").string() + " --device gpu");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--device"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(CliDevice, MoreThan64LanesAreRefusedOnTheCpu) {
  driveby::test::expect_study_refused(dir_, tiny_study("lanes = 65\n"), "study.lanes", "64");
  const fs::path cfg = write("s.toml", tiny_study());
  const CommandResult r = run(cfg.string() + " --out " + (dir_ / "out").string() + " --lanes 65");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--lanes"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at most 64"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(CliDevice, StudyRecordsTheDeviceOfItsRun) {
  const fs::path cfg = write("s.toml", tiny_study());
  const CommandResult r = run(cfg.string() + " --out " + (dir_ / "out").string() + " --threads 1 --device cpu");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto meta = nlohmann::json::parse(slurp(dir_ / "out" / "study.json"));
  EXPECT_EQ(meta["runs"].back()["device"], "cpu");
  EXPECT_EQ(meta["study"]["study"]["device"], "cpu");
}

TEST_F(CliDevice, SimulationDeviceCudaWithoutAGpuIsRefusedBeforeAnythingIsWritten) {
  if (gpu_) GTEST_SKIP() << "a GPU is present";
  const fs::path cfg = write("sim.toml", quick_simulation("device = \"cuda\"\n"));
  const CommandResult r = driveby::test::run_driveby("simulate " + cfg.string() + " --out " + (dir_ / "o").string(), dir_);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("simulation.device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(why_), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o" / "run.json"));
  EXPECT_FALSE(fs::exists(dir_ / "o" / "response.csv"));
}

TEST_F(CliDevice, SimulationDeviceCudaNeedsTheFastSolver) {
  const fs::path cfg = write("sim.toml", quick_simulation("device = \"cuda\"\nsolver = \"reference\"\n"));
  const CommandResult r = driveby::test::run_driveby("simulate " + cfg.string() + " --out " + (dir_ / "o").string(), dir_);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("simulation.device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fast"), std::string::npos) << r.err;
}

TEST_F(CliDevice, SimulationRecordsTheDevice) {
  const fs::path cfg = write("sim.toml", quick_simulation(""));
  const CommandResult r =
      driveby::test::run_driveby("simulate " + cfg.string() + " --out " + (dir_ / "o").string() + " --quiet", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto run = nlohmann::json::parse(slurp(dir_ / "o" / "run.json"));
  EXPECT_EQ(run["device"], "cpu");
  EXPECT_EQ(run["config"]["simulation"]["device"], "cpu");
}
