// End to end: `driveby simulate` with a [features] section on the paper's
// model (three ICE3 cars, ballasted track, 45 m bridge, 144 km/h), shortened
// to the passage of the instrumented car (simulation.duration = 2.5 s; the
// leading body centre leaves the bridge at 2.37 s and the last frame ends
// 57 ms later). Four crossings through the built binary:
//
//   ref      healthy, noise stream A          (the healthy reference)
//   healthy  healthy, noise stream B          -> di.csv = the null DI
//   dmg_L4   25 % over 1.2 m at L/4, stream B -> di.csv
//   dmg_L2   25 % over 1.2 m at L/2, stream B -> di.csv
//
// Noise level. At the paper's e = 5 % this model's damage signature in the
// car-body acceleration (noise-free DI ~ 0.01) is far below the DI that two
// independent noise draws give (~ 0.2-0.4, see docs/paper-reproduction.md):
// the upper filters (20-60 Hz) hold almost no car-body signal, so the noise
// sets their log energies. The check therefore uses e = 1e-5, where the noise
// DI is ~ 5e-4, and asserts what the pipeline must deliver: the damaged
// crossings' DI clearly above the null at both damage locations, every DI
// finite and non-negative, and the files, columns and run.json that go with it.
// Plus the [features] bad-input cases: exit code 2, a message naming the file
// and the key, no run.json left behind.
#include "apps/common/csv_table.hpp"

#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using driveby::app::CsvTable;

namespace {

using Result = driveby::test::CommandResult;
using driveby::test::slurp;

fs::path g_dir;

fs::path write(const std::string& name, const std::string& text) { return driveby::test::write_file(g_dir, name, text); }

Result run(const std::string& args) { return driveby::test::run_driveby(args, g_dir); }

/// The paper's model, 144 km/h, smooth track, cut after the leading car's passage.
std::string model(const std::string& damage) {
  // The fast solver (equal to the reference to 1e-8: test_fast_solver.cpp); ctest runs
  // each test in its own process, so the set-up crossings run once per test.
  return "[simulation]\nduration = 2.5\nsolver = \"fast\"\n"
         "[vehicle]\nmodel = \"car10\"\nspeed_kmh = 144\ncars = 3\ninstrumented_car = 1\n"
         "[track]\nmodel = \"ballasted\"\nirregularity = \"none\"\n"
         "[bridge]\nspan = 45\nmesh = 0.6\n" +
         damage;
}

std::string damage_at(double x) {
  std::ostringstream s;
  s << "[[bridge.damage]]\nposition = " << x << "\nlength = 1.2\nseverity = 0.25\n";
  return s.str();
}

std::string features(long seed, const std::string& extra = "") {
  return "[features]\nenabled = true\nchannel = \"body_acc\"\nnoise = 1e-5\nnoise_seed = " + std::to_string(seed) +
         "\n" + extra;
}

std::vector<double> di_column(const fs::path& dir) { return CsvTable::read(dir / "di.csv").column("di"); }

class FeaturesE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    g_dir = fs::temp_directory_path() / ("driveby_features_e2e_" + std::to_string(::getpid()));
    fs::remove_all(g_dir);
    fs::create_directories(g_dir);
    const std::string ref_line = "reference = \"ref\"\n";  // relative to the config file
    struct Job {
      const char* name;
      std::string config;
    };
    const Job jobs[] = {
        {"ref", model("") + features(101)},
        {"healthy", model("") + features(202, ref_line)},
        {"dmg_L4", model(damage_at(11.25)) + features(202, ref_line)},
        {"dmg_L2", model(damage_at(22.5)) + features(202, ref_line)},
    };
    for (const auto& j : jobs) {
      const fs::path cfg = write(std::string(j.name) + ".toml", j.config);
      const Result r = run("simulate '" + cfg.string() + "' --out '" + (g_dir / j.name).string() + "' --quiet");
      ASSERT_EQ(r.code, 0) << j.name << ": " << r.err;
    }
  }
  static void TearDownTestSuite() { fs::remove_all(g_dir); }

  void SetUp() override {
    for (const char* d : {"ref", "healthy", "dmg_L4", "dmg_L2"})
      if (!fs::exists(g_dir / d / "run.json")) GTEST_SKIP() << "suite set-up failed";
  }

  /// A bad [features] case: exit 2, one message naming the file and the key.
  void expect_bad(const std::string& name, const std::string& config, const std::string& key,
                  const std::string& also = "") {
    const fs::path cfg = write(name + ".toml", config);
    const fs::path out = g_dir / ("out_" + name);
    const Result r = run("simulate '" + cfg.string() + "' --out '" + out.string() + "' --quiet");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << "message must name the file: " << r.err;
    EXPECT_NE(r.err.find("'" + key + "'"), std::string::npos) << "message must name " << key << ": " << r.err;
    if (!also.empty()) {
      EXPECT_NE(r.err.find(also), std::string::npos) << "missing '" << also << "': " << r.err;
    }
    EXPECT_EQ(r.err.find("error:"), r.err.rfind("error:")) << "one message: " << r.err;
    EXPECT_FALSE(fs::exists(out / "run.json"));
    EXPECT_FALSE(fs::exists(out / "mfcc.csv"));
  }
};

}  // namespace

TEST_F(FeaturesE2E, OutputsAndRunJson) {
  const CsvTable mfcc = CsvTable::read(g_dir / "dmg_L2" / "mfcc.csv");
  ASSERT_EQ(mfcc.rows(), 22u);
  ASSERT_EQ(mfcc.names().size(), 3u + 48u);
  EXPECT_EQ(mfcc.names()[0], "frame");
  EXPECT_EQ(mfcc.names()[2], "position");
  EXPECT_EQ(mfcc.names()[3], "k1");
  EXPECT_EQ(mfcc.names().back(), "k48");
  const auto& pos = mfcc.column("position");
  EXPECT_DOUBLE_EQ(pos.front(), 0.0);
  EXPECT_NEAR(pos[11], 11 * 45.0 / 21.0, 1e-12);
  EXPECT_DOUBLE_EQ(pos.back(), 45.0);
  EXPECT_FALSE(fs::exists(g_dir / "ref" / "di.csv"));  // no reference, no DI

  const auto run = nlohmann::json::parse(std::ifstream(g_dir / "dmg_L2" / "run.json"));
  const auto& f = run["features"];
  EXPECT_EQ(f["channel"], "body_acc");
  EXPECT_EQ(f["framing"]["window"], 229);  // round(107.14 * 64/30) at 144 km/h, fs = 2 kHz
  EXPECT_EQ(f["mfcc"]["n_fft"], 4096);
  EXPECT_EQ(f["noise"]["stream"]["seed"], 202);
  EXPECT_EQ(f["noise"]["stream"]["purpose"], "measurement_noise");
  EXPECT_EQ(f["reference"]["noise"]["stream"]["seed"], 101);
  EXPECT_TRUE(f["reference"]["same_track_profile"].get<bool>());
  EXPECT_EQ(run["outputs"], nlohmann::json({"response.csv", "mfcc.csv", "di.csv", "run.json"}));
  EXPECT_EQ(run["config"]["features"]["enabled"], true);
  EXPECT_EQ(run["config"]["features"]["overlap"], 34.0 / 64.0);
}

TEST_F(FeaturesE2E, DamageRaisesDiAboveTheNoiseNullAtBothLocations) {
  const auto null = di_column(g_dir / "healthy");
  const double null_max = *std::max_element(null.begin(), null.end());
  for (const char* d : {"dmg_L4", "dmg_L2"}) {
    const auto di = di_column(g_dir / d);
    ASSERT_EQ(di.size(), null.size());
    for (double x : di) EXPECT_TRUE(std::isfinite(x) && x >= 0.0) << d;
    const double peak = *std::max_element(di.begin(), di.end());
    double mean = 0.0, null_mean = 0.0;
    for (std::size_t j = 0; j < di.size(); ++j) mean += di[j] / di.size(), null_mean += null[j] / di.size();
    std::printf("%s: DI peak %.4g mean %.4g; healthy-vs-healthy peak %.4g mean %.4g\n", d, peak, mean, null_max,
                null_mean);
    EXPECT_GT(peak, 3.0 * null_max) << d << ": damaged DI peak " << peak << ", healthy-vs-healthy peak " << null_max;
    EXPECT_GT(mean, 2.0 * null_mean) << d << ": damaged DI mean " << mean << ", null mean " << null_mean;
  }
}

TEST_F(FeaturesE2E, MismatchedReferenceIsRefused) {
  // 288 km/h: the bridge-aligned window and frame starts differ from the 144 km/h reference.
  std::string cfg = model(damage_at(22.5)) + features(7, "reference = \"ref\"\n");
  cfg.replace(cfg.find("speed_kmh = 144"), 15, "speed_kmh = 288");
  cfg.replace(cfg.find("duration = 2.5"), 14, "duration = 1.3");
  expect_bad("fast_vs_slow", cfg, "features.reference", "framing.window = 114 here, 229 in the reference");
  // Same framing, other MFCC options.
  expect_bad("filters", model("") + features(7, "reference = \"ref\"\nfilters = 40\n"), "features.reference",
             "mfcc.filters = 40 here, 50 in the reference");
  // A directory that is no finished run.
  fs::create_directories(g_dir / "empty_dir");
  expect_bad("unfinished", model("") + features(7, "reference = \"empty_dir\"\n"), "features.reference",
             "no run.json");
  expect_bad("missing", model("") + features(7, "reference = \"no_such_run\"\n"), "features.reference",
             "no such file");
}

TEST_F(FeaturesE2E, BadFeatureKeysAreRefused) {
  std::string channel = model("") + features(7);
  channel.replace(channel.find("channel = \"body_acc\""), 20, "channel = \"body_jerk\"");
  expect_bad("channel", channel, "features.channel", "channels: bridge_mid_disp");
  expect_bad("fmax", model("") + features(7, "fmax = 1500\n"), "features.fmax",
             "above the Nyquist frequency 1000 Hz");
  expect_bad("enabled", model("") + "[features]\nenabled = \"yes\"\n", "features.enabled", "true or false");
  expect_bad("unknown", model("") + features(7, "frame = 22\n"), "features.frame", "unknown key");
  expect_bad("window_with_bridge", model("") + features(7, "framing = \"bridge\"\nwindow = 256\n"),
             "features.window", "explicit");
  std::string short_run = model("") + features(7);
  short_run.replace(short_run.find("duration = 2.5"), 14, "duration = 2.0");
  expect_bad("too_short", short_run, "features.frames", "simulation.duration = 2 s");
}

// The pipeline's limits (docs/signal-processing.md, "Limits"): beyond them
// simulate used to die of std::bad_alloc (exit 1) or run an FFT of 2^23+.
TEST_F(FeaturesE2E, PipelineLimitsAreRefusedBySimulateAndStudy) {
  expect_bad("filters_huge", model("") + features(7, "filters = 100000\n"), "features.filters", "1024");
  expect_bad("nfft_huge", model("") + features(7, "nfft = 8388608\n"), "features.nfft", "4194304");
  expect_bad("window_huge", model("") + features(7, "window = 5000000\n"), "features.window", "4194304");
  const std::string study =
      "[study]\nseed = 7\nsamples = 1\n[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"
      "[[grid.damage]]\nname = \"healthy\"\n[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n"
      "[features]\n";
  for (const auto& [extra, key] : {std::pair<std::string, std::string>{"filters = 100000\n", "features.filters"},
                                   {"nfft = 8388608\n", "features.nfft"}}) {
    const fs::path cfg = write("study_" + key + ".toml", study + extra);
    const fs::path out = g_dir / ("study_out_" + key);
    const Result r = run("study '" + cfg.string() + "' --out '" + out.string() + "' --quiet");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("'" + key + "'"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out / "study.json"));
  }
}
