// study_device (apps/config/study_config.hpp): which device and how many lanes a
// study run uses, and what it refuses before anything is written.
#include "apps/common/input_error.hpp"
#include "apps/config/study_config.hpp"
#include "kernels/cuda/crossing_batch.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace driveby;

namespace {

app::StudyConfig study(const std::string& study_extra) {
  const fs::path p = fs::temp_directory_path() / ("driveby_study_device_" + std::to_string(::getpid()) + ".toml");
  std::ofstream(p) << "[study]\nseed = 7\nsamples = 2\n" << study_extra
                   << "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n[[grid.damage]]\nname = \"healthy\"\n"
                      "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
  app::StudyConfig c = app::load_study_config(p);
  fs::remove(p);
  return c;
}

}  // namespace

// The device never changes results (the fused CPU kernels and the GPU agree
// to the bit), so a study may resume on the other: not part of the hash.
TEST(StudyDevice, IsNotPartOfTheStudyHash) {
  const auto cpu = study("device = \"cpu\"\n"), cuda = study("device = \"cuda\"\n");
  EXPECT_EQ(cpu.device, vtbi::Device::cpu);
  EXPECT_EQ(cuda.device, vtbi::Device::cuda);
  EXPECT_EQ(cpu.hash, cuda.hash);
  EXPECT_EQ(cuda.resolved["study"]["device"], "cuda");
}

TEST(StudyDevice, LanesDefaultPerDeviceAndOptionsOverride) {
  const auto d = app::study_device(study(""), "", 0);
  EXPECT_EQ(d.device, vtbi::Device::cpu);
  EXPECT_EQ(d.name, "cpu");
  EXPECT_EQ(d.lanes, vtbi::FastCrossingBatch::default_lanes());
  EXPECT_EQ(app::study_device(study("lanes = 12\n"), "", 0).lanes, 12u);
  EXPECT_EQ(app::study_device(study("lanes = 12\n"), "", 5).lanes, 5u);
  // --device cpu over a file's cuda: the CPU, whatever the machine.
  EXPECT_EQ(app::study_device(study("device = \"cuda\"\n"), "cpu", 0).device, vtbi::Device::cpu);
}

TEST(StudyDevice, MoreThan64LanesOnlyOnTheGpu) {
  EXPECT_THROW(study("lanes = 65\n"), app::InputError);
  EXPECT_EQ(study("device = \"cuda\"\nlanes = 65536\n").lanes, 65536u);
  EXPECT_THROW(study("device = \"cuda\"\nlanes = 65537\n"), app::InputError);
  try {
    app::study_device(study(""), "", 65);
    FAIL() << "65 lanes on the CPU";
  } catch (const app::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--lanes"), std::string::npos) << e.what();
  }
  // A file meant for the GPU run on the CPU keeps the CPU's bound.
  EXPECT_THROW(app::study_device(study("device = \"cuda\"\nlanes = 100\n"), "cpu", 0), app::InputError);
}

TEST(StudyDevice, CudaWithoutAGpuNamesTheKey) {
  std::string why;
  if (vtbi::cuda::available(&why)) GTEST_SKIP() << "a GPU is present";
  try {
    app::study_device(study("device = \"cuda\"\n"), "", 0);
    FAIL() << "cuda without a GPU";
  } catch (const app::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("study.device"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
  }
  try {
    app::study_device(study(""), "cuda", 0);
    FAIL() << "--device cuda without a GPU";
  } catch (const app::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--device cuda"), std::string::npos) << e.what();
  }
}
