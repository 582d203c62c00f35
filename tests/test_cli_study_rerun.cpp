// Any crossing of a study re-runs alone with `driveby simulate`: the simulate
// configuration written from a crossings.csv row (speed, payload, EI factor,
// damage case, profile and noise stream ids) gives the study's DI of that
// sample bit for bit, and with the stream ids left at 0 it does not.
#include "cli_harness.hpp"
#include "hdf5_reader.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::slurp;

/// One car on a short bare bridge with a low-disturbance profile, payload and
/// EI drawn per crossing, noise on: every row of crossings.csv matters.
const std::string kStudy =
    "[study]\nseed = 11\nsamples = 2\nreference = \"fresh\"\n"
    "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
    "[[grid.damage]]\nname = \"healthy\"\n"
    "[[grid.damage]]\nname = \"d25\"\nregions = [{ position = 7.5, severity = 0.25 }]\n"
    "[variability]\npayload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
    "bridge_stiffness = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
    "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n"
    "[features]\nframes = 4\nnoise = 0.05\n[assessment]\ncrossings = [1]\n";

using Row = std::map<std::string, std::string>;

std::vector<std::string> cells(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream l(line);
  while (std::getline(l, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

/// A CSV file as rows keyed by the header's names.
std::vector<Row> rows(const fs::path& csv) {
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  const auto header = cells(line);
  std::vector<Row> out;
  while (std::getline(in, line)) {
    const auto c = cells(line);
    Row r;
    for (std::size_t i = 0; i < header.size() && i < c.size(); ++i) r[header[i]] = c[i];
    out.push_back(r);
  }
  return out;
}

/// A crossings.csv id as a TOML value: ids above 2^63 - 1 (the baseline's
/// 2^64 - 1) do not fit a TOML integer and go as a string of digits.
std::string toml_id(const std::string& v) {
  std::uint64_t x = 0;
  std::from_chars(v.data(), v.data() + v.size(), x);
  return x > 9223372036854775807ull ? "\"" + v + "\"" : v;
}

/// The simulate configuration of one crossing of kStudy from its row; with
/// `ids` false the stream ids are left at their defaults (0).
std::string simulate_config(const Row& r, bool ids, const std::string& reference) {
  std::string s = "[simulation]\ndt = 0.0005\n[vehicle]\nmodel = \"car10\"\ncars = 1\nspeed_kmh = " +
                  r.at("speed_kmh") + "\npayload = " + r.at("payload") +
                  "\n[track]\nmodel = \"none\"\nirregularity = \"low\"\nseed = 11\n";
  if (ids)
    for (const char* k : {"profile_scenario", "profile_sample", "profile_substream", "profile_crossing"})
      s += std::string(k) + " = " + toml_id(r.at(k)) + "\n";
  s += "[bridge]\nspan = 15\nei_factor = " + r.at("ei_factor") + "\n";
  if (r.at("damage") == "1") s += "[[bridge.damage]]\nposition = 7.5\nseverity = 0.25\n";
  s += "[features]\nenabled = true\nframes = 4\nnoise = 0.05\nnoise_seed = 11\nnoise_substream = " +
       r.at("noise_substream") + "\n";
  if (ids)
    for (const char* k : {"noise_scenario", "noise_sample", "noise_crossing"})
      s += std::string(k) + " = " + toml_id(r.at(k)) + "\n";
  if (!reference.empty()) s += "reference = \"" + reference + "\"\n";
  return s;
}

class StudyRerun : public driveby::test::ScratchDirTest {
 protected:
  StudyRerun() : ScratchDirTest("cli_study_rerun_") {}

  /// The DI column of `driveby simulate` on the test crossing `test` against
  /// a fresh run of the reference crossing `ref`.
  std::vector<std::string> simulate_di(const Row& ref, const Row& test, bool ids, const std::string& tag) {
    const fs::path ref_toml = write("ref_" + tag + ".toml", simulate_config(ref, ids, ""));
    const auto a = driveby::test::run_driveby("simulate '" + ref_toml.string() + "' --out '" +
                                                  (dir_ / ("ref_" + tag)).string() + "'",
                                              dir_);
    EXPECT_EQ(a.code, 0) << a.err;
    const fs::path test_toml = write("test_" + tag + ".toml", simulate_config(test, ids, "ref_" + tag));
    const auto b = driveby::test::run_driveby("simulate '" + test_toml.string() + "' --out '" +
                                                  (dir_ / ("test_" + tag)).string() + "'",
                                              dir_);
    EXPECT_EQ(b.code, 0) << b.err;
    std::vector<std::string> di;
    for (const Row& r : rows(dir_ / ("test_" + tag) / "di.csv")) di.push_back(r.at("di"));
    return di;
  }
};

TEST_F(StudyRerun, EveryCrossingOfAStudyReRunsAloneWithItsDi) {
  const fs::path study = write("study.toml", kStudy);
  const auto s = driveby::test::run_driveby("study '" + study.string() + "' --out '" + (dir_ / "s").string() + "'", dir_);
  ASSERT_EQ(s.code, 0) << s.err;
  const auto crossings = rows(dir_ / "s" / "crossings.csv");
  const auto samples = rows(dir_ / "s" / "samples.csv");
  // Scenario 1 (damage d25), sample 1: scenario and sample ids both non-zero.
  const auto find = [&](const std::string& role) {
    const auto it = std::find_if(crossings.begin(), crossings.end(), [&](const Row& r) {
      return r.at("role") == role && r.at("scenario") == "1" && r.at("sample") == "1";
    });
    EXPECT_NE(it, crossings.end()) << role;
    return *it;
  };
  const Row ref = find("reference"), test = find("test");
  ASSERT_EQ(test.at("damage"), "1");
  ASSERT_NE(test.at("payload"), "1");  // a drawn payload and EI, not the nominal ones
  ASSERT_NE(test.at("ei_factor"), "1");
  ASSERT_EQ(test.at("profile_scenario"), "1");
  ASSERT_EQ(test.at("noise_sample"), "1");
  std::vector<std::string> expected;
  for (const Row& r : samples)
    if (r.at("scenario") == "1" && r.at("sample") == "1") expected.push_back(r.at("di"));
  ASSERT_EQ(expected.size(), 4u);

  EXPECT_EQ(simulate_di(ref, test, /*ids=*/true, "ids"), expected);
  // The stream ids are what makes it the study's crossing: without them the
  // profile and the noise are those of scenario 0, sample 0.
  EXPECT_NE(simulate_di(ref, test, /*ids=*/false, "zero"), expected);
}

TEST_F(StudyRerun, BaselineRowsReRunToo) {
  // reference = "baseline" with the default shared profile: the baseline
  // crossing's row carries sample id 2^64 - 1, and so does every test
  // crossing's profile stream (it rides on the baseline's track). Both re-run
  // from their rows (the big ids as strings), giving the study's DI bit for bit.
  std::string text = kStudy;
  text.replace(text.find("reference = \"fresh\""), 19, "reference = \"baseline\"");
  const fs::path study = write("study_baseline.toml", text);
  const auto s = driveby::test::run_driveby("study '" + study.string() + "' --out '" + (dir_ / "b").string() + "'", dir_);
  ASSERT_EQ(s.code, 0) << s.err;
  const auto crossings = rows(dir_ / "b" / "crossings.csv");
  const auto samples = rows(dir_ / "b" / "samples.csv");
  const auto base = std::find_if(crossings.begin(), crossings.end(), [](const Row& r) { return r.at("role") == "baseline"; });
  ASSERT_NE(base, crossings.end());
  const auto test = std::find_if(crossings.begin(), crossings.end(), [](const Row& r) {
    return r.at("role") == "test" && r.at("scenario") == "1" && r.at("sample") == "1";
  });
  ASSERT_NE(test, crossings.end());
  EXPECT_EQ(base->at("noise_sample"), "18446744073709551615");
  EXPECT_EQ(test->at("profile_sample"), "18446744073709551615");
  std::vector<std::string> expected;
  for (const Row& r : samples)
    if (r.at("scenario") == "1" && r.at("sample") == "1") expected.push_back(r.at("di"));
  ASSERT_EQ(expected.size(), 4u);
  EXPECT_EQ(simulate_di(*base, *test, /*ids=*/true, "baseline"), expected);
}

TEST_F(StudyRerun, StoredFeaturesAreTheCrossingsMfccBitForBit) {
  // samples.h5 /features/mfcc of a test crossing equals `driveby simulate`'s
  // mfcc.csv of that crossing re-run alone from its crossings.csv row.
  const fs::path study = write("study.toml", kStudy + "[output]\nformat = \"hdf5\"\nfeatures = true\n");
  const auto s = driveby::test::run_driveby("study '" + study.string() + "' --out '" + (dir_ / "s").string() + "'", dir_);
  ASSERT_EQ(s.code, 0) << s.err;
  const auto crossings = rows(dir_ / "s" / "crossings.csv");
  auto find = [&](const std::string& role) {
    const auto it = std::find_if(crossings.begin(), crossings.end(), [&](const Row& r) {
      return r.at("role") == role && r.at("scenario") == "1" && r.at("sample") == "1";
    });
    EXPECT_NE(it, crossings.end()) << role;
    return *it;
  };
  const Row ref = find("reference"), test = find("test");
  (void)simulate_di(ref, test, /*ids=*/true, "ids");
  std::istringstream in(slurp(dir_ / "test_ids" / "mfcc.csv"));
  std::string line;
  std::getline(in, line);
  std::vector<double> expected;  // frame-major, as /features/mfcc
  std::size_t frames = 0;
  while (std::getline(in, line)) {
    const auto c = cells(line);
    for (std::size_t k = 3; k < c.size(); ++k) {
      double x = 0;
      std::from_chars(c[k].data(), c[k].data() + c[k].size(), x);
      expected.push_back(x);
    }
    ++frames;
  }
  ASSERT_EQ(frames, 4u);
  const driveby::test::h5::File f(dir_ / "s" / "samples.h5");
  ASSERT_TRUE(f.ok());
  const auto dims = driveby::test::h5::dims(f, "/features/mfcc");
  ASSERT_EQ(dims.size(), 3u);
  EXPECT_EQ(dims[0], 4u);  // 2 scenarios x 2 samples x 1 test crossing
  EXPECT_EQ(dims[1], frames);
  ASSERT_EQ(dims[1] * dims[2], expected.size());
  const auto all = driveby::test::h5::read<double>(f, "/features/mfcc");
  const std::uint64_t g = 1 * 2 + 1;  // scenario 1, sample 1
  EXPECT_EQ(driveby::test::h5::read<std::uint64_t>(f, "/features/sample")[g], g);
  EXPECT_EQ(driveby::test::h5::read<std::uint64_t>(f, "/features/crossing")[g], 0u);
  const std::size_t per = expected.size();
  for (std::size_t i = 0; i < per; ++i) {
    std::uint64_t a = 0, b = 0;
    std::memcpy(&a, &all[g * per + i], 8);
    std::memcpy(&b, &expected[i], 8);
    EXPECT_EQ(a, b) << "frame " << i / dims[2] << ", coefficient " << i % dims[2];
  }
}

TEST_F(StudyRerun, NewKeysAreCheckedAndAStudyRefusesThem) {
  const std::string base = "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n[bridge]\nspan = 15\n";
  const auto expect_bad = [&](const std::string& text, const std::string& key, const std::string& what) {
    const fs::path p = write("bad.toml", text);
    const auto r = driveby::test::run_driveby("simulate '" + p.string() + "' --out '" + (dir_ / "o").string() + "'", dir_);
    EXPECT_EQ(r.code, 2) << text;
    EXPECT_NE(r.err.find("bad.toml"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(key), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  };
  std::string t = base;
  expect_bad(t.replace(t.find("cars = 1"), 8, "cars = 1\npayload = 0"), "vehicle.payload", "line");
  t = base;
  expect_bad(t.replace(t.find("span = 15"), 9, "span = 15\nei_factor = -1"), "bridge.ei_factor", "line");
  t = base;
  expect_bad(t.replace(t.find("[bridge]"), 8, "profile_sample = -1\n[bridge]"), "track.profile_sample", "line");
  t = base;
  expect_bad(t.replace(t.find("[bridge]"), 8, "profile_crossing = 1.5\n[bridge]"), "track.profile_crossing", "line");
  expect_bad(base + "[features]\nnoise_scenario = \"a\"\n", "features.noise_scenario", "line");
  expect_bad(base + "[features]\nnoise_typo = 1\n", "features.noise_typo", "line");

  std::string refused = kStudy;
  refused.replace(refused.find("cars = 1"), 8, "cars = 1\npayload = 1.1");
  const auto r = driveby::test::run_driveby(
      "study '" + write("study_bad.toml", refused).string() + "' --out '" + (dir_ / "s").string() + "'", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("vehicle.payload"), std::string::npos) << r.err;
}

}  // namespace
