// montecarlo/results with several assessments per sample: the feature and
// crossings columns appear only for such a study, read back typed, and the
// reader's duplicate/order/count checks key on (scenario, sample, feature, n);
// the resume scan keeps whole samples only.
#include "montecarlo/results.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace driveby::montecarlo;

namespace {

constexpr std::size_t kFrames = 2;

Study two_variant_study() {
  Study st;
  st.samples = 3;
  st.speeds_kmh = {144.0};
  st.track_classes = {TrackClass::none};
  st.damage = {DamageCase{"healthy", {}, {}, {}}};
  st.features.frames = kFrames;
  FeatureVariant a, b;
  a.name = "paper";
  b.name = "low";
  a.options.frames = b.options.frames = kFrames;
  st.variants = {a, b};
  st.assessment.crossings = {1, 4};
  return st;
}

SampleResult result(std::uint64_t sample, bool fail_last = false) {
  SampleResult r;
  r.draw.sample = sample;
  r.draw.test.speed_kmh = 144.0;
  for (std::size_t v = 0; v < 2; ++v)
    for (std::uint64_t n : {1u, 4u}) {
      AssessmentResult a;
      a.variant = v;
      a.crossings = n;
      a.ok = !(fail_last && v == 1 && n == 4);
      if (a.ok)
        for (std::size_t j = 0; j < kFrames; ++j) {
          a.di.push_back(0.01 * static_cast<double>(100 * sample + 10 * v + n + j));
          a.position.push_back(static_cast<double>(j));
        }
      r.assessments.push_back(a);
    }
  return r;
}

class AssessmentResults : public ::testing::Test {
 protected:
  fs::path file_ = fs::temp_directory_path() / ("driveby_assess_" + std::to_string(::getpid()) + ".csv");
  Study st_ = two_variant_study();
  void TearDown() override { fs::remove(file_); }
  void write(const std::string& text) { std::ofstream(file_, std::ios::binary | std::ios::trunc) << text; }
  std::string rows(std::initializer_list<int> samples) {
    std::string t = samples_header(st_);
    for (int s : samples) append_sample_rows(t, st_, result(static_cast<std::uint64_t>(s), s == 2));
    return t;
  }
  std::vector<SampleView> read(std::vector<std::vector<SampleRow>>* keep = nullptr) {
    std::vector<SampleView> v;
    std::vector<std::vector<SampleRow>> own;
    auto& k = keep ? *keep : own;
    read_samples(file_, samples_layout(st_), [&](const SampleView& x) {
      k.emplace_back(x.rows.begin(), x.rows.end());
      v.push_back(x);
    });
    return v;
  }
  void expect_refused(const std::string& text, const std::string& what) {
    write(text);
    try {
      read();
      ADD_FAILURE() << "accepted; expected '" << what << "'";
    } catch (const ResultsError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
};

}  // namespace

TEST(AssessmentColumns, OnlyForAStudyWithSeveralAssessments) {
  Study st;
  EXPECT_EQ(samples_header(st), samples_header());
  EXPECT_EQ(samples_header().find("feature"), std::string::npos);
  st.assessment.crossings = {1, 2};
  EXPECT_EQ(samples_header(st).rfind("scenario,sample,feature,crossings,speed_kmh,", 0), 0u) << samples_header(st);
  Study named;
  FeatureVariant v;
  v.name = "low";
  named.variants = {v};
  EXPECT_TRUE(multi_assessment(named));
  v.name = "default";
  named.variants = {v};
  EXPECT_FALSE(multi_assessment(named));
}

TEST_F(AssessmentResults, RowsReadBackTypedInStudyOrder) {
  const std::string t = rows({0, 1});
  write(t);
  std::vector<std::vector<SampleRow>> keep;
  const auto views = read(&keep);
  ASSERT_EQ(views.size(), 8u);  // 2 samples x 2 variants x 2 n
  EXPECT_EQ(views[1].feature, "paper");
  EXPECT_EQ(views[1].crossings, 4u);
  EXPECT_EQ(views[2].feature, "low");
  EXPECT_EQ(views[2].variant, 1u);
  EXPECT_EQ(views[2].assessment, 0u);
  EXPECT_EQ(views[7].sample, 1u);
  EXPECT_EQ(keep[3][1].feature, "low");
  EXPECT_EQ(keep[3][1].crossings, 4u);
  EXPECT_EQ(keep[3][1].di, 0.01 * (10 + 4 + 1));
  std::string again = samples_header(st_);
  for (const auto& block : keep)
    for (const auto& r : block) append_row(again, r, true);
  EXPECT_EQ(again, t);
}

TEST_F(AssessmentResults, AFileWithoutTheColumnsReadsAsDefaultAndOne) {
  Study plain;
  plain.samples = 1;
  plain.speeds_kmh = {144.0};
  plain.track_classes = {TrackClass::none};
  plain.damage = {DamageCase{"healthy", {}, {}, {}}};
  plain.features.frames = 1;
  SampleResult r;
  r.di = {0.5};
  r.position = {1.0};
  std::string t = samples_header(plain);
  append_sample_rows(t, plain, r);
  write(t);
  std::vector<SampleRow> got;
  read_samples(file_, samples_layout(plain), [&](const SampleView& v) {
    EXPECT_EQ(v.feature, "default");
    EXPECT_EQ(v.crossings, 1u);
    got.assign(v.rows.begin(), v.rows.end());
  });
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].feature, "default");
  EXPECT_EQ(got[0].crossings, 1u);
}

TEST_F(AssessmentResults, RefusesUndeclaredDuplicateAndOutOfOrderBlocks) {
  const std::string header = samples_header(st_);
  std::string t = rows({0});
  std::string unknown = t;
  unknown.replace(unknown.find(",low,"), 5, ",high,");
  expect_refused(unknown, "column 'feature': 'high' is not a feature variant");
  std::string bad_n = t;
  bad_n.replace(bad_n.find(",paper,4,"), 9, ",paper,5,");
  expect_refused(bad_n, "column 'crossings': 5 is not a number of crossings");
  // The block (sample 0, low, 1) written twice.
  const std::string body = t.substr(header.size());
  const std::size_t low1 = body.find(",low,1,");
  const std::size_t start = body.rfind('\n', low1) + 1;
  const std::string block = body.substr(start, body.find(",low,4,") - start);
  const std::size_t low4 = body.rfind('\n', body.find(",low,4,")) + 1;
  expect_refused(header + body.substr(0, low4) + block + body.substr(low4),
                 "duplicate: sample 0 of scenario 0 (feature 'low', crossings 1)");
  // Variants swapped: 'low' before 'paper'.
  const std::size_t paper_end = body.rfind('\n', low1) + 1;
  expect_refused(header + body.substr(paper_end) + body.substr(0, paper_end),
                 "out of order: sample 0 of scenario 0 (feature 'paper', crossings 1) comes after");
  std::string short_block = t;
  const std::size_t second = short_block.find('\n', short_block.find(",paper,1,")) + 1;
  short_block.erase(second, short_block.find('\n', second) + 1 - second);  // frame 1 of (paper, 1)
  expect_refused(short_block, "(feature 'paper', crossings 1) has 1 frame rows, study.json says 2");
}

TEST_F(AssessmentResults, AFailedAssessmentIsOneRow) {
  write(rows({2}));
  std::vector<std::vector<SampleRow>> keep;
  const auto v = read(&keep);
  ASSERT_EQ(v.size(), 4u);
  EXPECT_FALSE(v[3].ok);
  ASSERT_EQ(keep[3].size(), 1u);
  EXPECT_EQ(keep[3][0].frame, -1);
}

TEST_F(AssessmentResults, ResumeKeepsWholeSamplesOnly) {
  const std::string one = rows({0});
  const std::string two = rows({0, 1});
  // Cut after sample 1's first three blocks (its last block is missing).
  const std::size_t cut = two.find(",low,4,", one.size());
  std::string t = two.substr(0, two.rfind('\n', cut) + 1);
  write(t);
  const ResumeScan s = scan_samples(file_, st_);
  EXPECT_EQ(s.samples_done, 1u);
  EXPECT_EQ(s.valid_bytes, one.size());
  EXPECT_EQ(s.file_bytes, t.size());
  write(two);
  EXPECT_EQ(scan_samples(file_, st_).samples_done, 2u);
}
