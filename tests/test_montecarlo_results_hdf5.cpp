// montecarlo/samples_hdf5 through the format-free SamplesWriter and
// read_samples: samples.h5 reads back as the very rows samples.csv does
// (every cell, bit for bit: empty ids, the 2^64 - 1 baseline id, failed
// assessments, several (variant, n), commits that cut chunks), the resume
// scan keeps whole committed samples, and a damaged file is a ResultsError.
#include "montecarlo/results.hpp"

#include "hdf5_reader.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace driveby::montecarlo;

namespace {

constexpr std::size_t kFrames = 3;

Study study() {
  Study st;
  st.samples = 5;
  st.speeds_kmh = {144.0};
  st.track_classes = {TrackClass::low};
  st.damage = {DamageCase{"healthy", {}, {}, {}}};
  st.features.frames = kFrames;
  FeatureVariant a, b;
  a.name = "paper";
  b.name = "low";
  a.options.frames = b.options.frames = kFrames;
  st.variants = {a, b};
  st.assessment.crossings = {1, 2};
  return st;
}

SampleResult result(std::uint64_t sample) {
  SampleResult r;
  r.index = sample;
  r.draw.sample = sample;
  r.draw.test.speed_kmh = 144.0 + 1.0 / 3.0 * static_cast<double>(sample);
  r.draw.test.track = sample % 2 ? TrackClass::low : TrackClass::none;  // profile ids set / empty
  r.draw.test.profile.sample = kBaselineSample;
  r.draw.test.profile.substream = 1;
  r.draw.reference.payload = std::nextafter(1.0, 2.0);
  for (std::size_t v = 0; v < 2; ++v)
    for (std::uint64_t n : {1u, 2u}) {
      AssessmentResult a;
      a.variant = v;
      a.crossings = n;
      a.ok = !(sample == 3 && v == 1);
      if (a.ok)
        for (std::size_t j = 0; j < kFrames; ++j) {
          a.di.push_back(std::sqrt(0.1 * static_cast<double>(100 * sample + 10 * v + n + j)));
          a.position.push_back(0.7 * static_cast<double>(j));
        }
      r.assessments.push_back(a);
    }
  return r;
}

struct Cells {
  std::vector<std::string> text;
  std::vector<std::uint64_t> bits;
};

/// Every cell of every row read back, doubles as bit patterns.
Cells read_all(const fs::path& file, const Study& st) {
  Cells c;
  read_samples(file, samples_layout(st), [&](const SampleView& v) {
    for (const SampleRow& r : v.rows)
      for_each_cell(r, [&](const char*, const auto& cell) {
        using T = std::decay_t<decltype(cell)>;
        if constexpr (std::is_same_v<T, cell::Real>) {
          std::uint64_t b = 0;
          std::memcpy(&b, &cell, 8);
          c.bits.push_back(std::isnan(cell) ? 1 : b);
        } else if constexpr (std::is_same_v<T, cell::OptCount>) {
          c.text.push_back(cell ? std::to_string(*cell) : "empty");
        } else if constexpr (std::is_same_v<T, cell::Text>) {
          c.text.push_back(cell);
        } else {
          c.text.push_back(std::to_string(cell));
        }
      });
  });
  return c;
}

class ResultsHdf5 : public ::testing::Test {
 protected:
  fs::path dir_ = fs::temp_directory_path() / ("driveby_results_hdf5_" + std::to_string(::getpid()));
  Study st_ = study();
  void SetUp() override { fs::create_directories(dir_); }
  void TearDown() override { fs::remove_all(dir_); }
  /// Writes samples [from, to) to `file` (resuming after `scan`), committed two at a time.
  void write(const fs::path& file, SamplesFormat format, std::uint64_t from, std::uint64_t to,
             const ResumeScan& scan = {}, std::size_t chunk_rows = 5) {
    SamplesOutput o;
    o.format = format;
    o.chunk_rows = chunk_rows;
    o.study_hash = "h";
    auto w = open_samples_writer(file, st_, o, scan);
    std::vector<SampleResult> rs;
    for (std::uint64_t s = from; s < to; ++s) rs.push_back(result(s));
    for (std::size_t i = 0; i < rs.size(); i += 2)
      w->append(std::span<const SampleResult>(rs.data() + i, std::min<std::size_t>(2, rs.size() - i)));
    w->close();
  }
};

}  // namespace

TEST_F(ResultsHdf5, ReadsBackAsTheCsvRowsCellForCell) {
  write(dir_ / "samples.csv", SamplesFormat::csv, 0, 5);
  for (std::size_t chunk : {1u, 5u, 4096u}) {
    const fs::path h5 = dir_ / ("c" + std::to_string(chunk) + ".h5");
    write(h5, SamplesFormat::hdf5, 0, 5, {}, chunk);
    const Cells a = read_all(dir_ / "samples.csv", st_), b = read_all(h5, st_);
    ASSERT_FALSE(a.text.empty());
    EXPECT_EQ(a.text, b.text) << "chunk " << chunk;
    EXPECT_EQ(a.bits, b.bits) << "chunk " << chunk;
  }
  // The ids the CSV writes empty and 2^64 - 1 both survive.
  const Cells c = read_all(dir_ / "c5.h5", st_);
  EXPECT_NE(std::find(c.text.begin(), c.text.end(), "empty"), c.text.end());
  EXPECT_NE(std::find(c.text.begin(), c.text.end(), std::to_string(kBaselineSample)), c.text.end());
}

TEST_F(ResultsHdf5, ResumeKeepsTheCommittedSamplesAndEqualsOneRun) {
  const fs::path one = dir_ / "one.h5", two = dir_ / "two.h5";
  write(one, SamplesFormat::hdf5, 0, 5);
  write(two, SamplesFormat::hdf5, 0, 3);
  SamplesOutput o;
  o.format = SamplesFormat::hdf5;
  const ResumeScan scan = scan_samples(two, st_, o);
  EXPECT_EQ(scan.samples_done, 3u);
  EXPECT_EQ(scan.rows, scan.file_rows);
  write(two, SamplesFormat::hdf5, 3, 5, scan);
  const Cells a = read_all(one, st_), b = read_all(two, st_);
  EXPECT_EQ(a.text, b.text);
  EXPECT_EQ(a.bits, b.bits);
  // A run that asks for features does not resume a file without them.
  o.features = true;
  EXPECT_THROW(scan_samples(two, st_, o), ResultsError);
}

TEST_F(ResultsHdf5, DamagedFilesAreResultsErrorsNamingTheFile) {
  const fs::path good = dir_ / "good.h5";
  write(good, SamplesFormat::hdf5, 0, 5);
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  for (const std::size_t keep : {std::size_t{0}, std::size_t{8}, bytes.size() / 3, bytes.size() - 1}) {
    const fs::path bad = dir_ / ("cut" + std::to_string(keep) + ".h5");
    std::ofstream(bad, std::ios::binary) << bytes.substr(0, keep);
    try {
      read_all(bad, st_);
      ADD_FAILURE() << "a file cut to " << keep << " bytes was read";
    } catch (const ResultsError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  }
  // A samples.csv is no samples.h5, and the reverse.
  std::ofstream(dir_ / "text.h5") << "scenario,sample\n";
  EXPECT_THROW(read_all(dir_ / "text.h5", st_), ResultsError);
}

TEST_F(ResultsHdf5, RootArraysHoldEachSamplesAssessmentsFailedOnesNaN) {
  // di[sample, assessment, frame] and ok[sample, assessment] against the
  // results written (sample 3's variant "low" failed), after a resume that
  // cuts a chunk (7 rows per chunk: 2 samples' arrays per chunk here).
  const fs::path one = dir_ / "arrays.h5";
  write(one, SamplesFormat::hdf5, 0, 3, {}, 7);
  SamplesOutput o;
  o.format = SamplesFormat::hdf5;
  write(one, SamplesFormat::hdf5, 3, 5, scan_samples(one, st_, o), 7);
  namespace h5 = driveby::test::h5;
  const h5::File f(one);
  ASSERT_TRUE(f.ok());
  const std::size_t S = 5, A = 4, F = kFrames;
  ASSERT_EQ(h5::dims(f, "/di"), (std::vector<hsize_t>{S, A, F}));
  EXPECT_EQ(h5::read_strings(f, "/assessment"),
            (std::vector<std::string>{"paper:n1", "paper:n2", "low:n1", "low:n2"}));
  EXPECT_EQ(h5::read<std::uint64_t>(f, "/crossings"), (std::vector<std::uint64_t>{1, 2, 1, 2}));
  EXPECT_EQ(h5::read<std::uint64_t>(f, "/sample"), (std::vector<std::uint64_t>{0, 1, 2, 3, 4}));
  const std::vector<double> di = h5::read<double>(f, "/di"), speed = h5::read<double>(f, "/speed_kmh");
  const std::vector<std::uint8_t> ok = h5::read<std::uint8_t>(f, "/ok");
  const std::vector<double> position = h5::read<double>(f, "/position");
  for (std::size_t j = 0; j < F; ++j) EXPECT_EQ(position[j], 0.7 * static_cast<double>(j));
  for (std::uint64_t s = 0; s < S; ++s) {
    const SampleResult r = result(s);
    EXPECT_EQ(speed[s], r.draw.test.speed_kmh);
    for (std::size_t a = 0; a < A; ++a) {
      const AssessmentResult& x = r.assessments[a];
      EXPECT_EQ(ok[s * A + a], x.ok ? 1 : 0) << s << " " << a;
      for (std::size_t j = 0; j < F; ++j) {
        const double got = di[(s * A + a) * F + j];
        if (x.ok) EXPECT_EQ(got, x.di[j]) << s << " " << a << " " << j;
        else EXPECT_TRUE(std::isnan(got)) << s << " " << a << " " << j;
      }
    }
  }
}
