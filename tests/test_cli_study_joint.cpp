// `driveby study` with the joint score and the condition gates: the gates'
// kept fractions in study.json, gated-out assessments failed (never a NaN
// score), joint the same in every frame and byte-identical across threads
// and lanes; bad keys, a gate that leaves too few training crossings and a
// model order the training set cannot support exit 2 naming the key before
// any crossing runs; analyze --score joint writes condition_tail.csv.
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// One car on a short bare bridge, four frames, speed sd 1 km/h and payload
/// +-5 %, n = 1 and 4, a speed gate of 1 km/h.
std::string study(const std::string& scores, const std::string& assessment = "speed_window_kmh = 1.0\n",
                  int samples = 8) {
  return "[study]\nseed = 3\nsamples = " + std::to_string(samples) +
         "\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
         "[features]\nframes = 4\nfilters = 20\nfmax = 15\nnoise = 0.05\n"
         "[assessment]\ncrossings = [1, 4]\n" +
         assessment + scores;
}

const std::string kJoint =
    "[scores]\ntraining_crossings = 60\nkinds = [\"di\", \"regressed\", \"joint\"]\npayload_error_sd = 0.01\n"
    "joint_order = 2\n";

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream l(line);
  while (std::getline(l, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

class StudyJoint : public driveby::test::StudyCliTest {
 protected:
  StudyJoint() : StudyCliTest("joint_") {}
};

}  // namespace

TEST_F(StudyJoint, GatesAndJointScores) {
  const std::string text = study(kJoint);
  const std::string a = samples(text, "a", "--threads 1 --lanes 1");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(samples(text, "b", "--threads 2 --lanes 4"), a);
  std::istringstream in(a);
  std::string line;
  std::getline(in, line);
  const auto header = split(line);
  ASSERT_EQ(header.back(), "joint");
  std::size_t ok_col = 0, frame_col = 0, n_col = 0, sample_col = 1;
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "ok") ok_col = i;
    if (header[i] == "frame") frame_col = i;
    if (header[i] == "crossings") n_col = i;
  }
  std::size_t ok_rows = 0, failed_rows = 0;
  std::string joint_of_assessment, key;
  while (std::getline(in, line)) {
    const auto c = split(line);
    const std::string k = c[0] + "/" + c[sample_col] + "/" + c[n_col];
    if (c[ok_col] == "0") {
      EXPECT_EQ(c.back(), "") << line;  // a gated-out assessment: no score at all
      ++failed_rows;
      continue;
    }
    ASSERT_FALSE(c.back().empty()) << line;
    EXPECT_GE(std::stod(c.back()), 0.0);
    // joint is one number per assessment, written in every frame.
    if (c[frame_col] == "0") key = k, joint_of_assessment = c.back();
    else EXPECT_EQ(c.back(), joint_of_assessment) << line;
    EXPECT_EQ(k, key);
    ++ok_rows;
  }
  EXPECT_GT(ok_rows, 0u);
  const auto meta = nlohmann::json::parse(slurp(dir_ / "a" / "study.json"));
  const auto& g = meta["runs"][0]["gates"];
  // 16 samples x max n = 4 test crossings; a 1 km/h gate on sd 1 km/h keeps ~68 %.
  EXPECT_EQ(g["test_crossings"], 64);
  EXPECT_GT(g["test_kept"].get<int>(), 30);
  EXPECT_LT(g["test_kept"].get<int>(), 64);
  EXPECT_EQ(g["training_crossings"], 60);
  EXPECT_LT(g["training_kept"].get<int>(), 60);
  EXPECT_FALSE(meta["runs"][0].contains("training_failures"));
  // n = 1 assessments whose crossing is outside the gate fail (one row each).
  EXPECT_GT(failed_rows, 0u);
  // Fewer crossings are simulated than without the gate.
  const std::string plain = samples(study(kJoint, ""), "plain");
  const auto pmeta = nlohmann::json::parse(slurp(dir_ / "plain" / "study.json"));
  EXPECT_LT(meta["runs"][0]["crossings"].get<long>(), pmeta["runs"][0]["crossings"].get<long>());
  EXPECT_FALSE(pmeta["runs"][0].contains("gates"));

  // analyze --score joint: the tail table and the gates in report.json.
  const CommandResult r = driveby::test::run_driveby(
      "analyze " + (dir_ / "a").string() + " --no-figures --bootstrap 0 --score joint --out " + (dir_ / "an").string(),
      dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("gates: kept "), std::string::npos) << r.out;
  const std::string tail = slurp(dir_ / "an" / "condition_tail.csv");
  EXPECT_EQ(tail.rfind("feature,crossings,speed_kmh,track_class,axis,bin_lo,bin_hi,healthy,above_threshold,", 0), 0u)
      << tail;
  const auto report = nlohmann::json::parse(slurp(dir_ / "an" / "report.json"));
  EXPECT_EQ(report["condition_tail"]["gates"]["test_kept"], g["test_kept"]);
  // Each axis bins every healthy ok assessment once: with the gate, no
  // assessment of n = 1 lies beyond 1 km/h.
  std::size_t speed_healthy = 0, payload_healthy = 0;
  for (const auto& row : report["condition_tail"]["rows"]) {
    const std::size_t h = row["healthy"].get<std::size_t>();
    if (row["axis"] == "speed_offset_kmh") speed_healthy += h;
    else payload_healthy += h;
    if (row["axis"] == "speed_offset_kmh" && row["crossings"] == 1) {
      if (!row["bin_lo"].is_null()) EXPECT_GE(row["bin_lo"].get<double>(), -1.0) << row.dump();
      if (!row["bin_hi"].is_null()) EXPECT_LE(row["bin_hi"].get<double>(), 1.0) << row.dump();
      EXPECT_FALSE(row["bin_lo"].is_null() || row["bin_hi"].is_null()) << row.dump();
    }
  }
  EXPECT_EQ(speed_healthy, payload_healthy);
  EXPECT_GT(speed_healthy, 0u);
}

TEST_F(StudyJoint, BadInputExitsTwoNamingTheKey) {
  // A gate that keeps almost nothing: 0.01 km/h of sd 1 km/h.
  expect_bad(study(kJoint, "speed_window_kmh = 0.01\n"), "assessment.speed_window_kmh", "training crossings");
  expect_bad(study(kJoint, "payload_window = 0.0001\n"), "assessment.payload_window", "needs at least");
  // The per-frame kinds at n = 4 need 6 x 4 kept crossings.
  expect_bad(study("[scores]\ntraining_crossings = 26\nkinds = [\"regressed\"]\n"), "assessment.speed_window_kmh",
             "at least 24");
  // Order 3 has 10 terms: 12 crossings are too few.
  expect_bad(study("[scores]\ntraining_crossings = 12\nkinds = [\"joint\"]\njoint_order = 3\n", ""),
             "scores.joint_order", "at least 13");
  expect_bad(study("[scores]\nkinds = [\"joint\"]\njoint_order = 4\n", ""), "scores.joint_order", "");
  expect_bad(study("[scores]\nkinds = [\"regressed\"]\njoint_order = 2\n", ""), "scores.joint_order", "joint");
  expect_bad(study("[scores]\nkinds = [\"joint\"]\nshrinkage = \"ridge\"\n", ""), "scores.shrinkage", "");
  expect_bad(study("[scores]\nkinds = [\"joint\"]\n", "average = \"energy\"\n"), "scores.kinds", "mfcc");
  expect_bad(study("", "speed_window_kmh = -1\n"), "assessment.speed_window_kmh", "");
  expect_bad(study("", "payload_window = 2\n"), "assessment.payload_window", "");
}
