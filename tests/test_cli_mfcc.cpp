// `driveby mfcc` / `driveby di` through the built binary, and the CSV reader.
#include "apps/common/csv_table.hpp"
#include "kernels/signal/signal.hpp"

#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace sig = driveby::signal;
using driveby::app::CsvTable;
using driveby::app::InputError;

namespace {

using Result = driveby::test::CommandResult;
using driveby::test::slurp;

class CliMfcc : public driveby::test::ScratchDirTest {
 protected:
  CliMfcc() : ScratchDirTest("cli_mfcc_") {}
  /// Signal CSV: t, a, b with fs = 2000 Hz, n samples.
  fs::path signal(const std::string& name, std::size_t n, double extra_tone = 0.0) {
    std::ostringstream s;
    s << "# synthetic record\nt,a,b\n";
    for (std::size_t i = 0; i < n; ++i) {
      const double t = static_cast<double>(i) / 2000.0;
      const double a = std::sin(2 * std::numbers::pi * 3.0 * t) + 0.3 * std::sin(2 * std::numbers::pi * 17.0 * t) +
                       0.01 * std::sin(2 * std::numbers::pi * 41.0 * t * t) +
                       extra_tone * std::sin(2 * std::numbers::pi * 9.0 * t);
      s << driveby::app::format_number(t) << ',' << driveby::app::format_number(a) << ','
        << driveby::app::format_number(2 * a) << '\n';
    }
    return write(name, s.str());
  }
  Result run(const std::string& args) { return driveby::test::run_driveby(args, dir_); }
  static std::string q(const fs::path& p) {
    std::string s(1, '\'');  // built by appends: GCC 12 -Wrestrict misfires on "'" + str
    s.append(p.string());
    s.push_back('\'');
    return s;
  }

};

#define EXPECT_CONTAINS(hay, needle) \
  EXPECT_NE(std::string(hay).find(needle), std::string::npos) << "missing '" << (needle) << "' in: " << (hay)

void expect_bad_input(const Result& r) {
  EXPECT_EQ(r.code, 2) << r.err;
  // "driveby mfcc: error: ..." or "driveby di: error: ..."
  EXPECT_TRUE(r.err.rfind("driveby mfcc: error: ", 0) == 0 || r.err.rfind("driveby di: error: ", 0) == 0) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

}  // namespace

// ------------------------------------------------------------ bad input

TEST_F(CliMfcc, MissingColumnNamesFileAndListsColumns) {
  const auto f = signal("s.csv", 4000);
  const auto r = run("mfcc " + q(f) + " --column acc");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, f.string());
  EXPECT_CONTAINS(r.err, "no column 'acc'");
  EXPECT_CONTAINS(r.err, "available: t, a, b");
}

TEST_F(CliMfcc, NonNumericCellNamesFileLineAndColumn) {
  const auto f = write("bad.csv", "# c\nt,a\n0,1\n0.0005,2\n0.001,x3\n0.0015,4\n");
  const auto r = run("mfcc " + q(f) + " --column a");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, f.string() + ": line 5, column 'a': not a number: 'x3'");
}

TEST_F(CliMfcc, RaggedRowAndUnreadableFile) {
  const auto f = write("rag.csv", "t,a\n0,1\n0.0005\n");
  auto r = run("mfcc " + q(f) + " --column a");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "line 3: ragged row");
  r = run("mfcc " + q(dir_ / "nope.csv") + " --column a");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "nope.csv: cannot open file");
}

TEST_F(CliMfcc, FewerSamplesThanOneWindow) {
  const auto f = signal("short.csv", 300);
  auto r = run("mfcc " + q(f) + " --column a --window 500");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, f.string());
  EXPECT_CONTAINS(r.err, "300 samples, fewer than one window of 500 samples");
  r = run("mfcc " + q(signal("tiny.csv", 20)) + " --column a");  // default 22 frames
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "tiny.csv");
  EXPECT_CONTAINS(r.err, "--frames");
  r = run("mfcc " + q(f) + " --column a --window 200 --hop 50 --frames 4");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--frames 4");
  EXPECT_CONTAINS(r.err, "at most 3 frames fit");
}

TEST_F(CliMfcc, FmaxAboveNyquistAndTooFewFilters) {
  const auto f = signal("s.csv", 4000);
  auto r = run("mfcc " + q(f) + " --column a --fmax 1500");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--fmax 1500 Hz is above the Nyquist frequency 1000 Hz");
  EXPECT_CONTAINS(r.err, f.string());
  r = run("mfcc " + q(f) + " --column a --filters 2");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--filters 2");
  r = run("di " + q(f) + " " + q(f) + " --column a --filters 1");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--filters 1");
}

TEST_F(CliMfcc, OtherOptionErrors) {
  const auto f = signal("s.csv", 4000);
  auto r = run("mfcc " + q(f) + " --column a --mel bark");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--mel 'bark'");
  r = run("mfcc " + q(f) + " --column a --noise 0.05");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--seed");
  r = run("mfcc " + q(f) + " --column a --nfft 64");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--nfft 64");
  const auto nt = write("not.csv", "a\n1\n2\n3\n");
  r = run("mfcc " + q(nt) + " --column a");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "--fs");
  const auto jit = write("jit.csv", "t,a\n0,1\n0.0005,2\n0.0011,3\n0.0015,4\n");
  r = run("mfcc " + q(jit) + " --column a");
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "line 4, column 't'");
  // Output into a missing directory: exit 2, no file.
  r = run("mfcc " + q(f) + " --column a --out " + q(dir_ / "no" / "dir.csv"));
  expect_bad_input(r);
  EXPECT_CONTAINS(r.err, "dir.csv");
}

// Inputs that used to end in std::bad_alloc (exit 1), a misnamed option or
// silent NaN cells: each is refused with exit 2 and a message naming the
// option (or the file, line and column of the offending sample).
TEST_F(CliMfcc, InputLimitsAreRefusedNamingTheOption) {
  const auto f = signal("s.csv", 4000);
  // One huge but finite cell (line 1 is the comment, 2 the header, 3 = t 0).
  std::string text = slurp(f);
  std::size_t pos = 0;
  for (int line = 1; line < 12; ++line) pos = text.find('\n', pos) + 1;
  const std::size_t comma = text.find(',', pos);
  text.replace(comma + 1, text.find(',', comma + 1) - comma - 1, "1e200");
  const auto huge = write("huge.csv", text);
  struct Case {
    std::string args;
    int code;
    std::string names;  // what the message must contain
  };
  const std::string F = q(f), H = q(huge);
  const Case cases[] = {
      {"mfcc " + F + " --column a --filters 100000", 2, "--filters 100000"},
      {"di " + F + " " + F + " --column a --filters 100000", 2, "--filters 100000"},
      {"mfcc " + F + " --column a --filters 1025", 2, "--filters 1025"},
      {"mfcc " + F + " --column a --nfft 4000000000", 2, "--nfft 4000000000"},
      {"di " + F + " " + F + " --column a --nfft 4194305", 2, "--nfft 4194305"},
      {"mfcc " + F + " --column a --nfft 0", 2, "--nfft 0"},
      {"mfcc " + F + " --column a --hop 0", 2, "--hop 0"},
      {"mfcc " + F + " --column a --window 0", 2, "--window 0"},
      {"mfcc " + F + " --column a --window 5000000", 2, "--window 5000000"},
      {"mfcc " + F + " --column a --noise 1e300 --seed 1", 2, "--noise 1e+300"},
      {"mfcc " + F + " --column a --noise -1 --seed 1", 2, "--noise -1"},
      {"mfcc " + H + " --column a", 2, "huge.csv: line 12, column 'a': 1e+200"},
      {"di " + F + " " + H + " --column a", 2, "huge.csv: line 12, column 'a'"},
      {"di " + H + " " + F + " --column a --window 200", 2, "huge.csv: line 12, column 'a'"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    const Result r = run(c.args);
    EXPECT_EQ(r.code, c.code) << r.err;
    expect_bad_input(r);
    EXPECT_CONTAINS(r.err, c.names);
  }
  // --hop 0 must not be reported as a window problem.
  EXPECT_EQ(run("mfcc " + F + " --column a --hop 0").err.find("--window"), std::string::npos);
}

TEST_F(CliMfcc, SamplesAtTheBoundGiveFiniteGainInvariantCoefficients) {
  // Eq. 7 drops the mean log energy, so a gain of 1e99 leaves the
  // coefficients unchanged: the bound leaves room for the FFT's sums.
  const auto f = signal("s.csv", 4000);
  const CsvTable in = CsvTable::read(f);
  std::ostringstream s;
  s << "t,a\n";
  for (std::size_t i = 0; i < in.rows(); ++i)
    s << driveby::app::format_number(in.column("t")[i]) << ',' << driveby::app::format_number(in.column("a")[i] * 1e99)
      << '\n';
  const auto big = write("big.csv", s.str());
  const auto r1 = run("mfcc " + q(f) + " --column a --out " + q(dir_ / "m1.csv"));
  const auto r2 = run("mfcc " + q(big) + " --column a --out " + q(dir_ / "m2.csv"));
  ASSERT_EQ(r1.code, 0) << r1.err;
  ASSERT_EQ(r2.code, 0) << r2.err;
  const CsvTable a = CsvTable::read(dir_ / "m1.csv"), b = CsvTable::read(dir_ / "m2.csv");
  ASSERT_EQ(a.names(), b.names());
  for (std::size_t c = 2; c + 1 < a.names().size(); ++c)  // the last column is zero up to rounding
    for (std::size_t j = 0; j < a.rows(); ++j) {
      const double x = a.column(a.names()[c])[j], y = b.column(b.names()[c])[j];
      ASSERT_TRUE(std::isfinite(y));
      EXPECT_NEAR(x, y, 1e-9 * std::max(1.0, std::abs(x))) << a.names()[c] << " frame " << j;
    }
}

// ------------------------------------------------------------ happy paths

TEST_F(CliMfcc, MfccWritesFramesAndMatchesKernel) {
  const auto f = signal("s.csv", 8000);
  const auto out = dir_ / "m.csv";
  const auto r = run("mfcc " + q(f) + " --column a --out " + q(out));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  // No temporary file left next to the output.
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  const CsvTable t = CsvTable::read(out);
  ASSERT_EQ(t.names().size(), 2u + 48u);
  EXPECT_EQ(t.names()[0], "frame");
  EXPECT_EQ(t.names()[1], "t_center");
  EXPECT_EQ(t.names()[2], "k1");
  EXPECT_EQ(t.names().back(), "k48");
  ASSERT_EQ(t.rows(), 22u);
  // Same numbers as the kernel on the same data (the CSV round-trips doubles).
  const CsvTable in = CsvTable::read(f);
  const auto& a = in.column("a");
  const auto fr = sig::covering_framing(a.size());
  const auto feat = sig::extract_mfcc(a, 2000.0, fr);
  for (std::size_t j = 0; j < 22; ++j) {
    EXPECT_EQ(t.column("frame")[j], static_cast<double>(j));
    EXPECT_NEAR(t.column("t_center")[j], fr.center_time(j, 2000.0), 1e-12);
    for (int k = 1; k <= 48; ++k)
      EXPECT_NEAR(t.column(std::string("k").append(std::to_string(k)))[j], feat.coefficients(static_cast<Eigen::Index>(j), k - 1),
                  1e-9 * (1 + std::abs(feat.coefficients(static_cast<Eigen::Index>(j), k - 1))));
  }
  // stdout when --out is absent; column b = 2 a gives the same coefficients (gain invariance).
  const auto r2 = run("mfcc " + q(f) + " --column b");
  ASSERT_EQ(r2.code, 0) << r2.err;
  std::istringstream s(r2.out);
  const CsvTable t2 = CsvTable::parse(s, "stdout");
  ASSERT_EQ(t2.rows(), 22u);
  for (std::size_t j = 0; j < 22; ++j) EXPECT_NEAR(t2.column("k3")[j], t.column("k3")[j], 1e-9 * (1 + std::abs(t.column("k3")[j])));
}

TEST_F(CliMfcc, ExplicitFramingOrthoAndNoise) {
  const auto f = signal("s.csv", 4000);
  auto r = run("mfcc " + q(f) + " --column a --window 400 --hop 200 --start 100 --dct ortho --filters 20 --fmax 50");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream s(r.out);
  const CsvTable t = CsvTable::parse(s, "stdout");
  EXPECT_EQ(t.rows(), (4000u - 100u - 400u) / 200u + 1u);
  EXPECT_EQ(t.names()[2], "k0");
  EXPECT_EQ(t.names().back(), "k17");
  EXPECT_NEAR(t.column("t_center")[1], (100 + 200 + 199.5) / 2000.0, 1e-12);
  // Noise: reproducible by seed, different for another seed.
  const auto n1 = run("mfcc " + q(f) + " --column a --noise 0.05 --seed 7");
  const auto n2 = run("mfcc " + q(f) + " --column a --noise 0.05 --seed 7");
  const auto n3 = run("mfcc " + q(f) + " --column a --noise 0.05 --seed 8");
  ASSERT_EQ(n1.code, 0) << n1.err;
  EXPECT_EQ(n1.out, n2.out);
  EXPECT_NE(n1.out, n3.out);
  // A small user n_fft warns once on stderr but succeeds.
  r = run("mfcc " + q(f) + " --column a --window 200 --nfft 256");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("driveby: warning: n_fft = 256", 0), 0u) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST_F(CliMfcc, DamageIndexZeroForIdenticalPositiveForChanged) {
  const auto h = signal("h.csv", 8000);
  const auto d = signal("d.csv", 8000, 0.2);
  const auto out = dir_ / "di.csv";
  auto r = run("di " + q(h) + " " + q(h) + " --column a --out " + q(out));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string text = slurp(out);
  EXPECT_EQ(text.rfind("frame,t_center,position,di\n", 0), 0u);
  EXPECT_CONTAINS(text, "\n0,0.18825,,0\n");  // frame 0: start 9, centre (9 + 367.5) / 2000 s; empty position; DI 0
  const CsvTable same = [&] {
    std::string body = text;  // position is empty: drop it to parse numerically
    std::string outtxt;
    std::istringstream in(body);
    std::string line;
    while (std::getline(in, line)) {
      const auto p = line.find(",,");
      outtxt += (p == std::string::npos ? line : line.substr(0, p) + ",0" + line.substr(p + 1)) + "\n";
    }
    std::istringstream s(outtxt);
    return CsvTable::parse(s, "di");
  }();
  ASSERT_EQ(same.rows(), 22u);
  for (double v : same.column("di")) EXPECT_EQ(v, 0.0);
  // A 9 Hz tone in the test record: DI > 0 in every frame; gain on either
  // record does not matter (column b = 2 a) with the paper's DCT.
  r = run("di " + q(h) + " " + q(d) + " --column a");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto r_b = run("di " + q(h) + " " + q(d) + " --column b");
  ASSERT_EQ(r_b.code, 0) << r_b.err;
  std::istringstream l1(r.out), l2(r_b.out);
  std::string x, y;
  std::getline(l1, x);
  std::getline(l2, y);
  int rows = 0;
  while (std::getline(l1, x) && std::getline(l2, y)) {
    const double dx = std::stod(x.substr(x.rfind(',') + 1)), dy = std::stod(y.substr(y.rfind(',') + 1));
    EXPECT_GT(dx, 0.01);
    EXPECT_NEAR(dx, dy, 1e-9 * dx);
    ++rows;
  }
  EXPECT_EQ(rows, 22);
}

// ------------------------------------------------------------ CSV reader

TEST(CsvTable, ParsesCommentsQuotesCrlfAndSigns) {
  std::istringstream s("# header comment\n\n\"t\" , a\r\n0,+1.5\r\n  # inner comment\n1e-3, -2\n");
  const auto t = CsvTable::parse(s, "mem.csv");
  EXPECT_EQ(t.names(), (std::vector<std::string>{"t", "a"}));
  EXPECT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.column("a"), (std::vector<double>{1.5, -2.0}));
  EXPECT_EQ(t.column("t")[1], 1e-3);
  EXPECT_EQ(t.line_of_row(1), 6u);
}

TEST(CsvTable, ErrorsNameSourceLineAndColumn) {
  auto msg = [](const std::string& text) {
    std::istringstream s(text);
    try {
      CsvTable::parse(s, "x.csv");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(msg("a,b\n1,2\n3,nan\n"), "x.csv: line 3, column 'b': non-finite value 'nan'");
  EXPECT_EQ(msg("a,b\n1,\n"), "x.csv: line 2, column 'b': empty cell");
  EXPECT_EQ(msg("a,b\n1,2,3\n"), "x.csv: line 2: ragged row: 3 cells, but the header has 2 columns");
  EXPECT_EQ(msg("a,a\n"), "x.csv: line 1: column name 'a' appears twice in the header");
  EXPECT_EQ(msg("# only\n"), "x.csv: no header row (the file is empty or all comments)");
  EXPECT_EQ(msg("a\n1e999\n"), "x.csv: line 2, column 'a': number '1e999' is out of the double range");
  std::istringstream s("a,b\n1,2\n");
  const auto t = CsvTable::parse(s, "y.csv");
  EXPECT_THROW(t.column("c"), InputError);
  try {
    t.column("c");
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "y.csv: no column 'c' (available: a, b)");
  }
}

TEST(CsvTable, WriterRoundTripsDoublesAndWritesAtomically) {
  driveby::app::CsvWriter w({"x", "y"});
  const double v[2] = {0.1 + 0.2, std::numeric_limits<double>::quiet_NaN()};
  w.add_row(v);
  EXPECT_EQ(w.text(), "x,y\n0.30000000000000004,\n");
  EXPECT_THROW(w.add_row(std::vector<double>{1.0}), std::invalid_argument);
  const fs::path p = fs::temp_directory_path() / ("driveby_csv_atomic_" + std::to_string(::getpid()) + ".csv");
  driveby::app::write_text_atomically(p, w.text());
  EXPECT_EQ(slurp(p), w.text());
  fs::remove(p);
}
