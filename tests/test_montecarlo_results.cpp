// montecarlo/results: the one writer and reader of samples.csv. Rows written
// by append_sample_rows read back as the same typed rows, and the reader
// refuses what resume and analyze must not take (duplicates, rows out of
// order, more samples than declared, a negative DI).
#include "montecarlo/results.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace driveby::montecarlo;

namespace {

constexpr std::size_t kFrames = 3;

SampleResult result(std::uint64_t scenario, std::uint64_t sample, bool ok = true) {
  SampleResult r;
  r.draw.scenario = scenario;
  r.draw.sample = sample;
  r.draw.test.speed_kmh = 144.5;
  r.draw.test.track = TrackClass::low;
  r.draw.test.profile.scenario = 7;
  r.draw.test.profile.sample = sample;
  r.ok = ok;
  if (ok)
    for (std::size_t j = 0; j < kFrames; ++j) {
      r.position.push_back(1.5 * static_cast<double>(j));
      r.di.push_back(0.1 * static_cast<double>(sample + j));
    }
  return r;
}

class Results : public ::testing::Test {
 protected:
  fs::path file_ = fs::temp_directory_path() / ("driveby_results_" + std::to_string(::getpid()) + ".csv");
  void TearDown() override { fs::remove(file_); }
  void write(const std::string& text) { std::ofstream(file_, std::ios::binary | std::ios::trunc) << text; }
  std::string rows(std::initializer_list<std::pair<int, int>> samples) {
    std::string t = samples_header();
    const Study study;
    for (const auto& [s, k] : samples) append_sample_rows(t, study, result(s, k));
    return t;
  }
  std::vector<SampleView> read(const SamplesLayout& layout, SamplesReadSummary* sum = nullptr) {
    std::vector<SampleView> v;
    std::vector<std::vector<SampleRow>> keep;
    const auto s = read_samples(file_, layout, [&](const SampleView& x) {
      keep.emplace_back(x.rows.begin(), x.rows.end());
      v.push_back(x);
    });
    if (sum) *sum = s;
    return v;
  }
  void expect_refused(const std::string& text, const SamplesLayout& layout, const std::string& what) {
    write(text);
    try {
      read(layout);
      ADD_FAILURE() << "accepted; expected '" << what << "'";
    } catch (const ResultsError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
};

const SamplesLayout kLayout{2, 3, kFrames, {"default"}, {1}, {}};

}  // namespace

TEST_F(Results, WrittenRowsReadBackTyped) {
  std::string t = rows({{0, 0}, {0, 1}});
  append_sample_rows(t, Study{}, result(1, 0, false));
  write(t);
  std::vector<SampleRow> all;
  const auto s = read_samples(file_, kLayout, [&](const SampleView& v) { all.insert(all.end(), v.rows.begin(), v.rows.end()); });
  EXPECT_EQ(s.samples, 3u);
  ASSERT_EQ(all.size(), 2 * kFrames + 1);
  EXPECT_EQ(all[4].sample, 1u);
  EXPECT_EQ(all[4].frame, 1);
  EXPECT_EQ(all[4].di, 0.1 * 2.0);
  EXPECT_EQ(all[4].di_max, 0.1 * 3.0);
  EXPECT_EQ(all[4].speed_kmh, 144.5);
  EXPECT_EQ(all[4].profile_scenario, 7u);
  EXPECT_FALSE(all[4].ref_profile_scenario);  // reference on track none: empty cells
  EXPECT_FALSE(all.back().ok);
  EXPECT_EQ(all.back().frame, -1);
  EXPECT_TRUE(std::isnan(all.back().di));
  // Written again from the typed rows: the same bytes.
  std::string again = samples_header();
  for (const auto& r : all) append_row(again, r);
  EXPECT_EQ(again, t);
}

TEST_F(Results, AnInterruptedTailIsReportedNotRefused) {
  std::string t = rows({{0, 0}, {0, 1}});
  t.resize(t.size() - 5);  // cut inside the last row
  write(t);
  SamplesReadSummary s;
  EXPECT_EQ(read(kLayout, &s).size(), 1u);
  EXPECT_TRUE(s.partial_line);
  EXPECT_TRUE(s.incomplete_last_sample);
}

TEST_F(Results, RefusesDuplicatesOrderAndCounts) {
  const std::string header = samples_header();
  const std::string a = rows({{0, 0}, {0, 1}});
  expect_refused(a + a.substr(header.size()), kLayout, "duplicate: sample 0 of scenario 0");
  expect_refused(rows({{0, 1}, {0, 0}}), kLayout, "out of order: sample 0 of scenario 0 comes after sample 1");
  expect_refused(rows({{1, 0}, {0, 2}}), kLayout, "out of order");
  expect_refused(rows({{0, 0}, {0, 3}}), kLayout, "more samples than study.json declares (3 per scenario");
  expect_refused(rows({{2, 0}}), kLayout, "scenario 2 is not in scenarios.csv");
  std::string neg = rows({{0, 0}});
  neg.replace(neg.find(",0.1,"), 5, ",-0.1,");  // frame 1's DI
  expect_refused(neg, kLayout, "column 'di': the DI must be finite and >= 0");
  std::string short_sample = rows({{0, 0}});
  short_sample.erase(short_sample.rfind('\n', short_sample.size() - 2) + 1);  // drop frame 2
  expect_refused(short_sample + rows({{0, 1}}).substr(header.size()), kLayout, "has 2 frame rows, study.json says 3");
  expect_refused("a,b\n1,2\n", kLayout, "no column 'scenario'");
}

TEST_F(Results, SkipsAByteOrderMark) {
  write("\xEF\xBB\xBF" + rows({{0, 0}}));
  EXPECT_EQ(read(kLayout).size(), 1u);
}

// Resume reads through the same reader: it gets its refusals, and keeps the
// complete samples at the head of a cut file.
TEST_F(Results, ResumeScanSharesTheChecks) {
  Study study;
  study.samples = 3;
  study.speeds_kmh = {144.0};
  study.track_classes = {TrackClass::low};
  study.damage = {DamageCase{"healthy", {}, {}, {}}, DamageCase{"d", {}, {}, {}}};
  study.features.frames = kFrames;
  ASSERT_EQ(scenarios(study).size(), 2u);
  const std::string header = samples_header();
  const std::string a = rows({{0, 0}, {0, 1}});
  write(a + a.substr(header.size()));
  EXPECT_THROW(
      try { scan_samples(file_, study); } catch (const ResultsError& e) {
        EXPECT_NE(std::string(e.what()).find("duplicate"), std::string::npos) << e.what();
        throw;
      },
      ResultsError);
  std::string cut = rows({{0, 0}, {0, 1}, {0, 2}});
  const std::size_t two = rows({{0, 0}, {0, 1}}).size();
  cut.resize(two + 10);
  write(cut);
  const ResumeScan s = scan_samples(file_, study);
  EXPECT_EQ(s.samples_done, 2u);
  EXPECT_EQ(s.valid_bytes, two);
  EXPECT_EQ(s.file_bytes, cut.size());
}
