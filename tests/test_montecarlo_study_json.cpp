// study.json's record (montecarlo/study_json.hpp): what the writer writes the
// reader reads back equal, a field of the wrong type is refused by its key,
// what a study.json of an earlier version lacks is inferred as the writer now
// records it, and the resume check refuses a study whose recorded study_hash
// or arithmetic differs from the run about to continue it.
#include "montecarlo/study_json.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace mc = driveby::montecarlo;
namespace simd = driveby::simd;
using nlohmann::json;

namespace {

/// A record with every field set, two runs (the first as a resumed study's
/// earlier run, with a key this version does not know).
mc::StudyRecord full_record() {
  mc::StudyRecord r;
  r.assessment = json{{"average", "mfcc"}, {"crossings", {1, 4}}, {"reference_crossings", 1}};
  r.damage_cases = std::vector<mc::DamageCaseRecord>{{"healthy", false}, {"random", true}};
  r.driveby_version = "0.1.0";
  r.feature_variants = std::vector<std::string>{"default", "noisy"};
  r.frames = 12;
  r.output = mc::OutputRecord{"hdf5", true, 4096};
  r.outputs = std::vector<std::string>{"samples.h5", "scenarios.csv", "crossings.csv", "study.json"};
  r.reference = json{{"mode", "fresh"}};
  r.samples_file = mc::SamplesFileRecord{mc::SamplesFormat::hdf5, "samples.h5"};
  r.samples_per_scenario = 4;
  r.samples_total = 8;
  r.scenarios = 2;
  r.scores = json{{"kinds", {"di", "pca"}}, {"pca_variance", 0.99}};
  r.score_columns = std::vector<std::string>{"pca"};
  r.seed = 3;
  r.status = "complete";
  r.streams = "Philox4x64-10";
  r.study = json{{"grid", {{"damage", json::array({{{"name", "healthy"}}})}}}};
  r.study_file = "s.toml";
  r.study_hash = "0123456789abcdef";
  r.variability = json{{"payload", "fixed at 1"}};
  mc::StudyRunRecord a;
  a.started = "2026-12-22T09:00:00Z";
  a.finished = "2026-12-22T09:00:01Z";
  a.ranks = 2;
  a.threads = 1;
  a.lanes = 16;
  a.device = "cpu";
  a.simd_width = 8;
  a.instruction_set = "avx512";
  a.arithmetic_revision = 2;
  a.resumed_at_sample = 0;
  a.wall_seconds = 0.125;
  a.samples = 3;
  a.crossings = 37;
  a.crossings_per_second = 296.0;
  a.structures_factorised = 2;
  a.failed_samples = 1;
  a.peak_rss_kib = std::vector<std::int64_t>{35704, 35100};
  a.rank0 = mc::Rank0Record{1024, 3, 0.25};
  a.training_crossings = 12;
  a.training_seconds = 0.5;
  a.scoring_seconds = 0.001;
  a.training_failures = std::vector<std::string>{"pca at 144 km/h: singular"};
  a.gates = mc::GateCountsRecord{40, 31, 12, 9};
  a.next_sample = 3;
  a.error = "disk full";
  a.other = json{{"a_later_field", {{"x", 1}}}};
  mc::StudyRunRecord b;
  b.started = "2026-12-22T09:01:00Z";
  b.resumed_at_sample = 3;
  b.instruction_set = "avx2";
  b.arithmetic_revision = 2;
  r.runs = {a, b};
  return r;
}

mc::StudyRecord read(const json& j, const std::string& dir = "") {
  mc::StudyRecord r;
  driveby::Problem p;
  EXPECT_TRUE(mc::read_study_record(j, dir, &r, &p)) << p.message();
  return r;
}

driveby::Problem refused(const json& j) {
  driveby::Problem p;
  EXPECT_FALSE(mc::read_study_record(j, "", nullptr, &p)) << j.dump();
  return p;
}

}  // namespace

TEST(StudyJson, WhatIsWrittenIsReadBackEqual) {
  const mc::StudyRecord r = full_record();
  EXPECT_EQ(read(json::parse(mc::study_json_text(r))), r);
  // The empty record too: nothing set, nothing invented.
  EXPECT_EQ(read(json::parse(mc::study_json_text(mc::StudyRecord{}))), mc::StudyRecord{});
  // Every field is in the text under its documented key (docs/studies.md).
  const json j = mc::to_json(r);
  for (const char* k : {"assessment", "damage_cases", "driveby_version", "feature_variants", "frames", "output",
                        "outputs", "reference", "runs", "samples_file", "samples_per_scenario", "samples_total",
                        "scenarios", "scores", "seed", "status", "streams", "study", "study_file", "study_hash",
                        "variability"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["scores"]["columns"], json({"pca"}));
  EXPECT_EQ(j["samples_file"], json({{"format", "hdf5"}, {"name", "samples.h5"}}));
  EXPECT_EQ(j["damage_cases"][1], json({{"name", "random"}, {"random", true}}));
  EXPECT_EQ(j["runs"][0]["gates"]["test_kept"], 31);
  EXPECT_EQ(j["runs"][0]["a_later_field"]["x"], 1) << "an unknown key of an earlier run is kept";
  EXPECT_EQ(j["runs"][0].size(), 26u) << j["runs"][0].dump();
}

TEST(StudyJson, AFieldOfTheWrongTypeIsNamedByItsKey) {
  const json good = mc::to_json(full_record());
  struct Case {
    const char* pointer;
    json value;
    const char* key;
    const char* what;
  };
  const Case cases[] = {
      {"/study_hash", 5, "study_hash", "must be a string (got number)"},
      {"/seed", -3, "seed", "must be an integer >= 0 (got number)"},
      {"/frames", 1.5, "frames", "must be an integer >= 0 (got number)"},
      {"/runs/0/arithmetic_revision", "two", "runs[0].arithmetic_revision", "must be an integer (got string)"},
      {"/runs/1/device", json::array(), "runs[1].device", "must be a string (got array)"},
      {"/runs/0/gates/test_kept", "31", "runs[0].gates.test_kept", "must be an integer >= 0 (got string)"},
      {"/runs/0/peak_rss_kib/1", "x", "runs[0].peak_rss_kib[1]", "must be an integer (got string)"},
      {"/runs/0/rank0", 7, "runs[0].rank0", "must be an object (got number)"},
      {"/runs", json::object(), "runs", "must be an array of objects (got object)"},
      {"/runs/0", "x", "runs[0]", "must be an object (got string)"},
      {"/output/features", 1, "output.features", "must be true or false (got number)"},
      {"/output/format", "parquet", "output.format", "must be \"csv\" or \"hdf5\""},
      {"/samples_file/format", "parquet", "samples_file.format", "must be \"csv\" or \"hdf5\""},
      {"/damage_cases/1/random", "yes", "damage_cases[1].random", "must be true or false (got string)"},
      {"/feature_variants", json::array(), "feature_variants", "non-empty"},
      {"/assessment/crossings", {4, 1}, "assessment.crossings", "ascending"},
      {"/scores/columns", {"pca", "cosine"}, "scores.columns", "\"cosine\" is not a score"},
  };
  for (const Case& c : cases) {
    json bad = good;
    bad[json::json_pointer(c.pointer)] = c.value;
    const driveby::Problem p = refused(bad);
    EXPECT_EQ(p.key, c.key) << c.pointer << ": " << p.message();
    EXPECT_NE(p.what.find(c.what), std::string::npos) << c.pointer << ": " << p.message();
  }
  json missing = good;
  missing["runs"][0]["gates"].erase("training_kept");
  EXPECT_EQ(refused(missing).key, "runs[0].gates.training_kept");
  EXPECT_EQ(refused(json::array()).key, "");
  EXPECT_EQ(refused(json::array()).what, "must be an object (got array)");
}

TEST(StudyJson, AStudyJsonOfAnEarlierVersionIsInferredAsTheWriterRecords) {
  // The resolved grid as study_config writes it: a fixed case, a case with a
  // drawn region value, a case with a drawn count.
  mc::StudyRecord now = full_record();
  now.study = json::parse(R"({"grid": {"damage": [
      {"name": "healthy", "regions": []},
      {"name": "d20", "regions": [{"position": 20.0, "length": 1.2, "severity": 0.2}]},
      {"name": "drawn", "regions": [{"position": {"distribution": "uniform", "min": 4.5, "max": 40.5},
                                     "length": 1.2, "severity": 0.1}]},
      {"name": "counted", "count": {"distribution": "uniform", "min": 1, "max": 3},
       "regions": [{"position": 10.0, "length": 1.2, "severity": 0.1}]}]}})");
  now.damage_cases =
      std::vector<mc::DamageCaseRecord>{{"healthy", false}, {"d20", false}, {"drawn", true}, {"counted", true}};
  json old = mc::to_json(now);
  old.erase("damage_cases");
  old.erase("samples_file");
  EXPECT_EQ(read(old), now);
  EXPECT_TRUE(read(old).random_case("drawn"));
  EXPECT_FALSE(read(old).random_case("d20"));
  // Without output.format either, the directory says: samples.h5 there or not.
  old.erase("output");
  now.output.reset();
  const std::string dir = ::testing::TempDir() + "study_json_old";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  now.samples_file = mc::SamplesFileRecord{mc::SamplesFormat::csv, "samples.csv"};
  EXPECT_EQ(read(old, dir), now);
  std::ofstream(dir + "/samples.h5") << "";
  now.samples_file = mc::SamplesFileRecord{mc::SamplesFormat::hdf5, "samples.h5"};
  EXPECT_EQ(read(old, dir), now);
  // What a run recorded before these fields were: revision 1, the CPU, SSE2.
  const mc::StudyRunRecord bare;
  EXPECT_EQ(bare.revision(), 1);
  EXPECT_EQ(bare.device_name(), "cpu");
  EXPECT_EQ(bare.instruction_set_name(), "sse2");
  std::filesystem::remove_all(dir);
}

TEST(StudyJson, ResumeIsRefusedWhenARecordedFieldDiffers) {
  const mc::StudyRecord r = full_record();  // runs on avx512 then avx2, revision 2
  const mc::ResumingRun same{"0123456789abcdef", "s.toml", 2, simd::InstructionSet::avx2, false};
  driveby::Problem p;
  EXPECT_TRUE(mc::resumable(r, same, &p)) << p.message();
  EXPECT_TRUE(mc::resumable(r, {same.study_hash, "s.toml", 2, simd::InstructionSet::sse2, true}, &p))
      << "the GPU fuses like AVX2: " << p.message();

  mc::ResumingRun other = same;
  other.study_hash = "fedcba9876543210";
  EXPECT_FALSE(mc::resumable(r, other, &p));
  EXPECT_EQ(p.key, "study_hash");
  EXPECT_NE(p.what.find("another study (study_hash 0123456789abcdef from s.toml"), std::string::npos) << p.what;

  other = same;
  other.arithmetic_revision = 3;
  EXPECT_FALSE(mc::resumable(r, other, &p));
  EXPECT_EQ(p.key, "runs[0].arithmetic_revision");
  EXPECT_NE(p.what.find("arithmetic_revision 2 in study.json, this build has 3"), std::string::npos) << p.what;

  other = same;
  other.instruction_set = simd::InstructionSet::sse2;
  EXPECT_FALSE(mc::resumable(r, other, &p));
  EXPECT_EQ(p.key, "runs[0].instruction_set");
  EXPECT_NE(p.what.find("set DRIVEBY_SIMD=avx512 to resume it"), std::string::npos) << p.what;

  mc::StudyRecord gpu = r;
  gpu.runs[1].device = "NVIDIA H100 80GB HBM3";
  EXPECT_FALSE(mc::resumable(gpu, other, &p));
  EXPECT_EQ(p.key, "runs[0].instruction_set") << "the first run that differs";
  gpu.runs.erase(gpu.runs.begin());
  EXPECT_FALSE(mc::resumable(gpu, other, &p));
  EXPECT_EQ(p.key, "runs[0].device");
  EXPECT_NE(p.what.find("the GPU's lane step"), std::string::npos) << p.what;

  // A run recorded without a revision counts as revision 1.
  mc::StudyRecord old = r;
  old.runs[1].arithmetic_revision.reset();
  EXPECT_FALSE(mc::resumable(old, same, &p));
  EXPECT_EQ(p.key, "runs[1].arithmetic_revision");
  EXPECT_NE(p.what.find("arithmetic_revision 1 in study.json"), std::string::npos) << p.what;
}

TEST(StudyJson, AnalysableNeedsTheStudysIdentityAndLayout) {
  mc::StudyRecord r = full_record();
  driveby::Problem p;
  EXPECT_TRUE(mc::analysable(r, &p)) << p.message();
  r.frames = 0;
  EXPECT_FALSE(mc::analysable(r, &p));
  EXPECT_EQ(p.key, "frames");
  r = full_record();
  r.seed.reset();
  EXPECT_FALSE(mc::analysable(r, &p));
  EXPECT_EQ(p.key, "seed");
  EXPECT_EQ(r.samples_recorded(), 3u);
  EXPECT_EQ(r.crossings(), (std::vector<std::uint64_t>{1, 4}));
  EXPECT_EQ(mc::StudyRecord{}.crossings(), (std::vector<std::uint64_t>{1}));
  EXPECT_EQ(mc::StudyRecord{}.variants(), (std::vector<std::string>{"default"}));
}
