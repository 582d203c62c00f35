// `driveby study` writing samples.h5 ([output] format = "hdf5" or --format
// hdf5): every dataset equals samples.csv's column bit for bit, analyze
// reads either to the same tables, an interrupted HDF5 study resumes to the
// uninterrupted file (rows past rows_committed dropped, kill -9 included),
// the feature datasets have their shape, and a damaged file or features
// without HDF5 exit 2 naming the file and the key.
#include "cli_harness.hpp"
#include "hdf5_reader.hpp"
#include "kernels/common/csv_cells.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace h5 = driveby::test::h5;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// One car on the bare bridge, a healthy and a random damage case (the
/// damage_* columns, text among them), two assessments (feature and
/// crossings columns), speed jitter and payload variability.
std::string study_text(const std::string& samples = "4", const std::string& output = "") {
  return "[study]\nseed = 3\nsamples = " + samples +
         "\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"random\"\n"
         "[[grid.damage.regions]]\n"
         "position = { distribution = \"uniform\", min = 4.5, max = 40.5 }\n"
         "length = 1.2\n"
         "severity = { distribution = \"uniform\", min = 0.05, max = 0.30 }\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n"
         "payload = { distribution = \"uniform\", min = 0.95, max = 1.05 }\n"
         "[features]\nnoise = 0.02\nframes = 6\n[assessment]\ncrossings = [1, 2]\n"
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n" + output;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string_view> cells;
  driveby::csv::split(line, cells);
  return {cells.begin(), cells.end()};
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};
Csv read_csv(const fs::path& p) {
  Csv c;
  std::istringstream in(slurp(p));
  std::string line;
  std::getline(in, line);
  c.header = split(line);
  while (std::getline(in, line)) c.rows.push_back(split(line));
  return c;
}

std::uint64_t bits(double x) {
  std::uint64_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

/// Every dataset of /samples against samples.csv's column of that name, in
/// the header's order, bit for bit (empty cell = NaN or _FillValue).
void expect_same_values(const fs::path& csv, const fs::path& h5file) {
  const Csv c = read_csv(csv);
  const h5::File f(h5file);
  ASSERT_TRUE(f.ok()) << h5file;
  EXPECT_EQ(h5::names(f, "/samples"), c.header);
  EXPECT_EQ(h5::string_attribute(f, "/", "columns"), c.header);
  EXPECT_EQ(h5::u64_attribute(f, "/", "rows_committed"), c.rows.size());
  ASSERT_FALSE(c.rows.empty());
  for (std::size_t k = 0; k < c.header.size(); ++k) {
    const std::string name = "/samples/" + c.header[k];
    ASSERT_EQ(h5::dims(f, name), std::vector<hsize_t>{c.rows.size()}) << name;
    const hid_t d = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
    const hid_t t = H5Dget_type(d);
    const H5T_class_t cls = H5Tget_class(t);
    const bool is_signed = cls == H5T_INTEGER && H5Tget_sign(t) == H5T_SGN_2;
    H5Tclose(t);
    H5Dclose(d);
    if (cls == H5T_FLOAT) {
      const auto v = h5::read<double>(f, name);
      for (std::size_t i = 0; i < c.rows.size(); ++i) {
        const std::string& s = c.rows[i][k];
        if (s.empty()) {
          EXPECT_TRUE(std::isnan(v[i])) << name << " row " << i;
          continue;
        }
        double x = 0;
        std::from_chars(s.data(), s.data() + s.size(), x);
        EXPECT_EQ(bits(v[i]), bits(x)) << name << " row " << i << ": " << s;
      }
    } else if (cls == H5T_INTEGER && is_signed) {
      const auto v = h5::read<std::int64_t>(f, name);
      for (std::size_t i = 0; i < c.rows.size(); ++i) EXPECT_EQ(std::to_string(v[i]), c.rows[i][k]) << name;
    } else if (cls == H5T_INTEGER) {
      const auto v = h5::read<std::uint64_t>(f, name);
      const std::uint64_t empty = h5::u64_attribute(f, name, "_FillValue");
      for (std::size_t i = 0; i < c.rows.size(); ++i) {
        if (c.rows[i][k].empty()) EXPECT_EQ(v[i], empty) << name << " row " << i;
        else EXPECT_EQ(std::to_string(v[i]), c.rows[i][k]) << name << " row " << i;
      }
    } else {
      EXPECT_EQ(cls, H5T_STRING) << name;
      const auto v = h5::read_strings(f, name);
      for (std::size_t i = 0; i < c.rows.size(); ++i) EXPECT_EQ(v[i], c.rows[i][k]) << name;
    }
  }
}

class StudyHdf5 : public driveby::test::ScratchDirTest {
 protected:
  StudyHdf5() : ScratchDirTest("study_hdf5_") {}
  CommandResult run(const std::string& args, const std::string& env = "") {
    return driveby::test::run_driveby("study " + args + " --quiet", dir_, env);
  }
  /// Runs the study `text` into dir_/name; returns that directory.
  fs::path study(const std::string& text, const std::string& name, const std::string& opts = "--threads 2") {
    const fs::path cfg = write(name + ".toml", text);
    const fs::path out = dir_ / name;
    const CommandResult r = run(cfg.string() + " --out " + out.string() + " " + opts);
    EXPECT_EQ(r.code, 0) << r.err;
    return out;
  }
};

}  // namespace

TEST_F(StudyHdf5, EveryDatasetEqualsTheCsvColumnBitForBit) {
  const fs::path csv = study(study_text(), "csv");
  const fs::path hdf = study(study_text("4", "[output]\nformat = \"hdf5\"\n"), "hdf");
  ASSERT_FALSE(fs::exists(hdf / "samples.csv"));
  expect_same_values(csv / "samples.csv", hdf / "samples.h5");
  EXPECT_EQ(slurp(csv / "crossings.csv"), slurp(hdf / "crossings.csv"));
  const h5::File f(hdf / "samples.h5");
  const auto meta = nlohmann::json::parse(slurp(hdf / "study.json"));
  EXPECT_EQ(h5::string_attribute(f, "/", "study_hash"), std::vector<std::string>{meta["study_hash"].get<std::string>()});
  EXPECT_EQ(h5::string_attribute(f, "/", "driveby_version"),
            std::vector<std::string>{meta["driveby_version"].get<std::string>()});
  EXPECT_EQ(h5::string_attribute(f, "/samples/speed_kmh", "units"), std::vector<std::string>{"km/h"});
  EXPECT_EQ(h5::string_attribute(f, "/samples/position", "units"), std::vector<std::string>{"m"});
  EXPECT_EQ(meta["outputs"][0], "samples.h5");
  // --format overrides the file, both ways.
  const fs::path flag = study(study_text(), "flag", "--threads 1 --format hdf5");
  expect_same_values(csv / "samples.csv", flag / "samples.h5");
  const fs::path back = study(study_text("4", "[output]\nformat = \"hdf5\"\n"), "back", "--format csv");
  EXPECT_EQ(slurp(back / "samples.csv"), slurp(csv / "samples.csv"));
  EXPECT_FALSE(fs::exists(back / "samples.h5"));
}

TEST_F(StudyHdf5, AnalyzeGivesTheSameFilesFromEitherFormat) {
  const fs::path csv = study(study_text(), "csv");
  const fs::path hdf = study(study_text(), "hdf", "--threads 2 --format hdf5");
  for (const auto& [dir, out] : {std::pair{csv, dir_ / "a_csv"}, std::pair{hdf, dir_ / "a_hdf"}}) {
    const CommandResult r = driveby::test::run_driveby(
        "analyze " + dir.string() + " --out " + out.string() + " --no-figures --bootstrap 50", dir_);
    ASSERT_EQ(r.code, 0) << r.err;
  }
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "a_csv")) {
    const std::string name = e.path().filename().string();
    ASSERT_TRUE(fs::exists(dir_ / "a_hdf" / name)) << name;
    ++files;
    if (name == "report.json") {  // names the study directory, which differs
      auto a = nlohmann::json::parse(slurp(e.path())), b = nlohmann::json::parse(slurp(dir_ / "a_hdf" / name));
      ASSERT_TRUE(a.contains("inputs") && a["inputs"].contains("study_dir")) << a.dump().substr(0, 300);
      for (const char* k : {"study_dir", "study_file"}) {
        a["inputs"].erase(k);
        b["inputs"].erase(k);
      }
      EXPECT_EQ(a, b);
    } else {
      EXPECT_EQ(slurp(e.path()), slurp(dir_ / "a_hdf" / name)) << name;
    }
  }
  EXPECT_GE(files, 5u);
}

TEST_F(StudyHdf5, InterruptedAndResumedEqualsUninterrupted) {
  // Chunks of 5 rows: commits cut samples, and the resume starts mid-chunk.
  const std::string text = study_text("4", "[output]\nformat = \"hdf5\"\nchunk_rows = 5\n");
  const fs::path full = study(text, "full");
  const fs::path cfg = write("s.toml", text);
  const fs::path out = dir_ / "cut";
  CommandResult r = run(cfg.string() + " --out " + out.string() + " --threads 2", "DRIVEBY_STUDY_STOP_AFTER=3");
  ASSERT_EQ(r.code, 130) << r.err;
  std::uint64_t committed = 0;
  {
    // What a kill mid-write leaves: rows past rows_committed (here junk).
    const h5::File f(out / "samples.h5", /*write=*/true);
    ASSERT_TRUE(f.ok());
    committed = h5::u64_attribute(f, "/", "rows_committed");
    ASSERT_GT(committed, 0u);
    ASSERT_LT(committed, h5::dims(h5::File(full / "samples.h5"), "/samples/di")[0]);
    for (const std::string& name : h5::names(f, "/samples")) {
      const hid_t d = H5Dopen2(f.id(), ("/samples/" + name).c_str(), H5P_DEFAULT);
      const hsize_t more = committed + 3;
      ASSERT_GE(H5Dset_extent(d, &more), 0);
      if (name == "di") {  // junk values in the extra rows
        const hid_t fs_ = H5Dget_space(d);
        const hsize_t start = committed, count = 3;
        H5Sselect_hyperslab(fs_, H5S_SELECT_SET, &start, nullptr, &count, nullptr);
        const hid_t ms = H5Screate_simple(1, &count, nullptr);
        const double junk[3] = {-1.0, -2.0, -3.0};
        ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, ms, fs_, H5P_DEFAULT, junk), 0);
        H5Sclose(ms);
        H5Sclose(fs_);
      }
      H5Dclose(d);
    }
  }
  // A resume that computes nothing still drops them.
  r = run(cfg.string() + " --out " + out.string() + " --resume", "DRIVEBY_STUDY_STOP_AFTER=0");
  ASSERT_EQ(r.code, 130) << r.err;
  {
    const h5::File f(out / "samples.h5");
    for (const std::string& name : h5::names(f, "/samples"))
      EXPECT_EQ(h5::dims(f, "/samples/" + name), std::vector<hsize_t>{committed}) << name;
  }
  r = run(cfg.string() + " --out " + out.string() + " --resume --threads 1 --lanes 4");
  ASSERT_EQ(r.code, 0) << r.err;
  const h5::File a(full / "samples.h5"), b(out / "samples.h5");
  ASSERT_EQ(h5::names(a, "/samples"), h5::names(b, "/samples"));
  for (const std::string& name : h5::names(a, "/samples")) {
    const std::string p = "/samples/" + name;
    if (name == "feature" || name == "damage_regions") {
      EXPECT_EQ(h5::read_strings(a, p), h5::read_strings(b, p)) << name;
      continue;
    }
    const auto x = h5::read<double>(a, p), y = h5::read<double>(b, p);
    ASSERT_EQ(x.size(), y.size()) << name;
    for (std::size_t i = 0; i < x.size(); ++i) EXPECT_EQ(bits(x[i]), bits(y[i])) << name << " row " << i;
  }
  EXPECT_EQ(h5::u64_attribute(a, "/", "rows_committed"), h5::u64_attribute(b, "/", "rows_committed"));
  EXPECT_EQ(slurp(full / "crossings.csv"), slurp(out / "crossings.csv"));
  EXPECT_EQ(nlohmann::json::parse(slurp(out / "study.json"))["status"], "complete");
}

TEST_F(StudyHdf5, KilledMidWriteResumesOrIsRefusedByName) {
  // One sample per chunk and one thread: the file is written all along.
  const std::string text = study_text("40", "[output]\nformat = \"hdf5\"\nchunk_rows = 12\n");
  const fs::path full = study(text, "full");
  const fs::path cfg = write("s.toml", text);
  const fs::path out = dir_ / "killed";
  const std::string bin = DRIVEBY_BINARY;
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open((dir_ / "killed.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execl(bin.c_str(), bin.c_str(), "study", cfg.c_str(), "--out", out.c_str(), "--threads", "1", "--quiet",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Kill it once the file has grown to a third of the whole study's.
  const std::uintmax_t third = fs::file_size(full / "samples.h5") / 3;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::error_code ec;
  auto size = [&] {
    const std::uintmax_t n = fs::file_size(out / "samples.h5", ec);
    return ec ? 0 : n;
  };
  while (std::chrono::steady_clock::now() < until && size() < third) ::usleep(2000);
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the study ended before it was killed: " << slurp(dir_ / "killed.log");
  const CommandResult r = run(cfg.string() + " --out " + out.string() + " --resume --threads 2");
  if (r.code == 2) {  // refused: must name the file
    EXPECT_NE(r.err.find("samples.h5"), std::string::npos) << r.err;
    return;
  }
  ASSERT_EQ(r.code, 0) << r.err;
  const h5::File a(full / "samples.h5"), b(out / "samples.h5");
  for (const char* name : {"scenario", "sample", "frame", "di", "speed_kmh"}) {
    const auto x = h5::read<double>(a, "/samples/" + std::string(name)),
               y = h5::read<double>(b, "/samples/" + std::string(name));
    ASSERT_EQ(x.size(), y.size()) << name;
    for (std::size_t i = 0; i < x.size(); ++i) ASSERT_EQ(bits(x[i]), bits(y[i])) << name << " row " << i;
  }
}

TEST_F(StudyHdf5, FeatureDatasetsHoldEveryTestCrossing) {
  const fs::path out = study(study_text("3", "[output]\nformat = \"hdf5\"\nfeatures = true\n"), "feat");
  const h5::File f(out / "samples.h5");
  ASSERT_TRUE(f.ok());
  // 2 scenarios x 3 samples x 2 test crossings (crossings = [1, 2]), 6 frames, K = 48 (n_points 50).
  EXPECT_EQ(h5::dims(f, "/features/mfcc"), (std::vector<hsize_t>{12, 6, 48}));
  EXPECT_EQ(h5::read<std::uint64_t>(f, "/features/crossing"),
            (std::vector<std::uint64_t>{0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1}));
  EXPECT_EQ(h5::read<std::uint64_t>(f, "/features/sample"),
            (std::vector<std::uint64_t>{0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5}));
  const auto m = h5::read<double>(f, "/features/mfcc");
  for (double x : m) ASSERT_TRUE(std::isfinite(x));
  // Distinct crossings, distinct features.
  EXPECT_NE(std::vector<double>(m.begin(), m.begin() + 288), std::vector<double>(m.begin() + 288, m.begin() + 576));
  // Without features: no /features group.
  const fs::path plain = study(study_text("3", "[output]\nformat = \"hdf5\"\n"), "plain");
  EXPECT_TRUE(h5::dims(h5::File(plain / "samples.h5"), "/features/mfcc").empty());
}

TEST_F(StudyHdf5, DamagedFilesExitTwoNamingTheFile) {
  const fs::path hdf = study(study_text(), "hdf", "--threads 2 --format hdf5");
  const std::string whole = slurp(hdf / "samples.h5");
  auto analyze_with = [&](const std::string& name, const std::string& bytes) {
    const fs::path d = dir_ / name;
    fs::create_directories(d);
    for (const char* f : {"study.json", "scenarios.csv", "crossings.csv"}) fs::copy_file(hdf / f, d / f);
    std::ofstream(d / "samples.h5", std::ios::binary) << bytes;
    const CommandResult r = driveby::test::run_driveby("analyze " + d.string() + " --no-figures", dir_);
    EXPECT_EQ(r.code, 2) << name << ": " << r.err;
    EXPECT_NE(r.err.find((d / "samples.h5").string()), std::string::npos) << name << ": " << r.err;
    EXPECT_EQ(r.err.find("HDF5-DIAG"), std::string::npos) << "HDF5's own error stack must stay quiet: " << r.err;
    return d;
  };
  analyze_with("half", whole.substr(0, whole.size() / 2));
  analyze_with("head", whole.substr(0, 100));
  analyze_with("junk", "not an HDF5 file\n");
  analyze_with("empty", "");
  // Bytes flipped inside a chunk of /samples/di: its checksum fails.
  const auto [at, size] = h5::first_chunk(h5::File(hdf / "samples.h5"), "/samples/di");
  ASSERT_GT(size, 8u);
  std::string flipped = whole;
  for (std::size_t i = at + size / 2; i < at + size / 2 + 4; ++i) flipped[i] = static_cast<char>(~flipped[i]);
  const fs::path d = analyze_with("flipped", flipped);
  // Resume of a cut file: refused, nothing changed.
  const fs::path cfg = write("s.toml", study_text());
  {
    const CommandResult r = run(cfg.string() + " --out " + d.string() + " --resume --format hdf5");
    EXPECT_EQ(r.code, 2) << "a resume reads every committed row: " << r.err;
  }
  std::ofstream(hdf / "samples.h5", std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() / 2);
  const std::string meta = slurp(hdf / "study.json");
  const CommandResult r = run(cfg.string() + " --out " + hdf.string() + " --resume --format hdf5");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find((hdf / "samples.h5").string()), std::string::npos) << r.err;
  EXPECT_EQ(slurp(hdf / "study.json"), meta);
  EXPECT_EQ(slurp(hdf / "samples.h5"), whole.substr(0, whole.size() / 2));
}

TEST_F(StudyHdf5, BadOutputKeysAreRefused) {
  const fs::path dir = dir_;
  driveby::test::expect_study_refused(dir, study_text("4", "[output]\nfeatures = true\n"), "output.features",
                                      "\"hdf5\"");
  driveby::test::expect_study_refused(dir, study_text("4", "[output]\nformat = \"xml\"\n"), "output.format",
                                      "'hdf5'");
  driveby::test::expect_study_refused(dir, study_text("4", "[output]\nformat = \"hdf5\"\nfeatures = 1\n"),
                                      "output.features", "true or false");
  driveby::test::expect_study_refused(dir, study_text("4", "[output]\nformat = \"hdf5\"\nchunk_rows = 0\n"),
                                      "output.chunk_rows", "1048576");
  driveby::test::expect_study_refused(dir, study_text("4", "[output]\ncolour = 1\n"), "output.colour");
  // The flag cannot rescue features with csv, and the file's hdf5 loses to --format csv.
  const fs::path cfg = write("f.toml", study_text("4", "[output]\nformat = \"hdf5\"\nfeatures = true\n"));
  const CommandResult r = run(cfg.string() + " --out " + (dir_ / "o").string() + " --format csv");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("output.features"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o"));
  // A study written as CSV does not resume as HDF5.
  const fs::path csv = study(study_text(), "csv");
  const std::string before = slurp(csv / "samples.csv");
  const CommandResult x = run(write("s.toml", study_text()).string() + " --out " + csv.string() + " --resume --format hdf5");
  EXPECT_EQ(x.code, 2);
  EXPECT_NE(x.err.find("samples.csv"), std::string::npos) << x.err;
  EXPECT_FALSE(fs::exists(csv / "samples.h5"));
  EXPECT_EQ(slurp(csv / "samples.csv"), before);
}
