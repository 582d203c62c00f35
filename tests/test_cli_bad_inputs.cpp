// Bad inputs of `driveby simulate` and `driveby study`, one table: each case
// is a small hand-made file, the exit code it must give and the key (and the
// line, where the file sets it) its one message must name. Every case is
// refused before anything is integrated, so the table runs in seconds; none
// may leave or remove anything in --out.
#include "cli_harness.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using driveby::test::CommandResult;
using driveby::test::slurp;

/// A moving force over the bare bridge (lines 1-7; the bridge keys from line 8).
std::string simulate_file(const std::string& simulation = "duration = 0.05\n", const std::string& bridge = "",
                          const std::string& vehicle = "model = \"moving_force\"\n", const std::string& track = "model = \"none\"\n") {
  return "[simulation]\n" + simulation + "[vehicle]\nspeed_kmh = 144\n" + vehicle + "[track]\n" + track +
         "[bridge]\nspan = 45\n" + bridge;
}

/// One car on the bare bridge, one healthy scenario.
std::string study_file(const std::string& study = "", const std::string& model = "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n",
                       const std::string& variability = "") {
  return "[study]\nseed = 1\n" + study + "[grid]\nspeeds_kmh = [144]\n[[grid.damage]]\nname = \"healthy\"\n" +
         "[variability]\n" + variability + model;
}

struct BadInput {
  std::string name;     ///< test label
  std::string command;  ///< "simulate" or "study"
  std::string text;     ///< the file
  std::string key;      ///< what the message must name
  std::string line;     ///< "" or the "(line N)" it must show
  std::string absent;   ///< "" or text the message must not hold
  int code = 2;
};

std::vector<BadInput> cases() {
  const std::string long_name(4000, 'k');
  std::string regions = "[bridge]\nspan = 45\nmesh = 0.6\ndamage = [";
  for (int i = 0; i < 200; ++i) regions += std::string(i ? ", " : "") + "{ position = 22.5, severity = 0.1 }";
  regions += "]\n";
  std::string many_regions;
  for (int i = 0; i < 101; ++i) many_regions += "[[bridge.damage]]\nseverity = 0.1\n";
  std::string many_cases = "[[grid.damage]]\nname = \"many\"\nregions = [\n";
  for (int i = 0; i < 101; ++i) many_cases += "  { severity = 0.1 },\n";
  many_cases += "]\n";
  std::string deep_arrays = "[simulation]\nduration = 0.05\nx = ", deep_tables = deep_arrays;
  for (int i = 0; i < 6000; ++i) deep_arrays += "[\n";
  for (int i = 0; i < 6000; ++i) deep_arrays += "]\n";
  for (int i = 0; i < 600; ++i) deep_tables += "{a=";  // inline tables stay on one line (< 4096 characters)
  deep_tables += "1" + std::string(600, '}') + "\n";
  // Brackets inside strings and comments do not nest: 40 of each stay legal.
  const std::string quoted = "# " + std::string(40, '[') + "\n[simulation]\nduration = 0.05\nnote = \"" + std::string(40, '[') + "\"\n";
  // The paper's bridge at 0.001 km/h: 755 million steps of 0.5 ms.
  const std::string crawling = "[study]\nseed = 1\n[grid]\nspeeds_kmh = [0.001]\n[[grid.damage]]\nname = \"healthy\"\n"
                               "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n";
  std::string huge = simulate_file();
  while (huge.size() <= (1u << 20)) huge += "# a comment line that makes the file large, one of many\n";
  return {
      // Sizes refused before allocating (simulate).
      {"SimulateTinyDt", "simulate", simulate_file("duration = 0.05\ndt = 1e-12\n", "mesh = 0.6\n"), "simulation.dt", "(line 3)", "bad_alloc"},
      {"SimulateSmallDtWholeCrossing", "simulate", simulate_file("dt = 1e-7\n", "mesh = 0.6\n"), "simulation.dt", "(line 2)", ""},
      {"SimulateFineMesh", "simulate", simulate_file("duration = 0.05\n", "mesh = 0.001\n"), "bridge.mesh", "(line 10)", "bad_alloc"},
      {"SimulateFineRailMesh", "simulate",
       simulate_file("duration = 0.05\n", "mesh = 0.6\n", "model = \"moving_force\"\n",
                     "model = \"ballasted\"\napproach = 5000\nexit = 5000\nrail_mesh = 0.025\n"),
       "track.rail_mesh", "(line 10)", "bad_alloc"},
      {"SimulateTooManyRegions", "simulate", simulate_file("duration = 0.05\n", "mesh = 0.6\n" + many_regions), "bridge.damage",
       "(line 11)", ""},
      // The model's own checks, naming the key and its line (simulate).
      {"SimulateMeshNotDividingSpan", "simulate", simulate_file("duration = 0.05\n", "mesh = 0.7\n"), "bridge.mesh", "(line 10)", ""},
      {"SimulateMeshEqualToSpan", "simulate", simulate_file("duration = 0.05\n", "mesh = 45\n"), "bridge.mesh", "(line 10)", ""},
      {"SimulateSameDampingModes", "simulate", simulate_file("duration = 0.05\n", "damping_modes = [1, 1]\n"),
       "bridge.damping_modes", "(line 10)", ""},
      {"SimulateInstrumentedCarMissing", "simulate",
       simulate_file("duration = 0.05\n", "", "model = \"car10\"\ncars = 1\ninstrumented_car = 2\n"),
       "vehicle.instrumented_car", "(line 7)", ""},
      {"SimulateShortBogieSpacing", "simulate",
       simulate_file("duration = 0.05\n", "", "model = \"car10\"\ncars = 1\nbogie_spacing = 2.0\n"), "vehicle.bogie_spacing",
       "(line 7)", ""},
      {"SimulateApproachNotOnRailMesh", "simulate",
       simulate_file("duration = 0.05\n", "", "model = \"moving_force\"\n", "model = \"ballasted\"\napproach = 40.1\n"),
       "track.approach", "(line 8)", ""},
      // The file itself (simulate).
      {"SimulateLongLine", "simulate", "[simulation]\nduration = 0.05\n[vehicle]\nmodel = \"moving_force\"\n[track]\nmodel = \"none\"\n" + regions,
       "line 10", "", ""},
      {"SimulateHugeFile", "simulate", huge, "1048576", "", ""},
      // ~6,000 nested arrays or inline tables overflowed the parser's stack (exit 139).
      {"SimulateDeepArrays", "simulate", deep_arrays, "line 35", "nest deeper than 32", ""},
      {"SimulateDeepInlineTables", "simulate", deep_tables, "line 3", "nest deeper than 32", ""},
      {"StudyDeepArrays", "study", study_file("x = " + std::string(40, '[') + std::string(40, ']') + "\n"), "line 3",
       "nest deeper than 32", ""},
      // Counted outside strings and comments only: refused for the unknown key, not the brackets.
      {"SimulateBracketsInStrings", "simulate", quoted + "[vehicle]\nspeed_kmh = 144\n", "unknown key 'simulation.note'", "(line 4)",
       "nest"},
      {"SimulateLongUnknownKey", "simulate", simulate_file("duration = 0.05\n" + long_name + " = 1\n"), "unknown key", "(line 3)",
       long_name.substr(0, 100)},
      // Study: model errors name the model key and line, never features.frames.
      {"StudyTinyDt", "study", study_file("dt = 1e-12\n"), "study.dt", "(line 3)", "features"},
      {"StudyMeshNotDividingSpan", "study", study_file("", "[bridge]\nmesh = 0.7\n"), "bridge.mesh", "(line 9)", "features.frames"},
      {"StudyMeshEqualToSpan", "study", study_file("", "[bridge]\nmesh = 45\n"), "bridge.mesh", "(line 9)", "features.frames"},
      {"StudySameDampingModes", "study", study_file("", "[bridge]\ndamping_modes = [1, 1]\n"), "bridge.damping_modes", "(line 9)",
       "features.frames"},
      {"StudyInstrumentedCarMissing", "study", study_file("", "[vehicle]\ncars = 1\ninstrumented_car = 2\n"),
       "vehicle.instrumented_car", "(line 10)", "features.frames"},
      {"StudyShortBogieSpacing", "study", study_file("", "[vehicle]\ncars = 1\nbogie_spacing = 2.0\n"), "vehicle.bogie_spacing",
       "(line 10)", "features.frames"},
      {"StudyApproachNotOnRailMesh", "study", study_file("", "[vehicle]\ncars = 1\n[track]\napproach = 40.1\n"), "track.approach",
       "(line 11)", "features.frames"},
      {"StudyFineMesh", "study", study_file("", "[bridge]\nmesh = 0.001\n"), "bridge.mesh", "(line 9)", "bad_alloc"},
      {"StudyTooManyRegions", "study", study_file() + many_cases, "grid.damage[2].regions", "", ""},
      // Study: numbers.
      {"StudyHugeSamples", "study", study_file("samples = 99999999999999999999\n"), "study.samples", "(line 3)", "9223372036854775807"},
      {"StudyZeroSamples", "study", study_file("samples = 0\n"), "study.samples", "[1, 1000000000]", "[0,"},
      {"StudyBareNegativePayload", "study", study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n", "payload = -1.0\n"),
       "variability.payload", "(line 8)", ""},
      // Quantisation is part of the support: these round a draw to a speed < 0 or a factor of 0.
      {"StudyQuantisedJitter", "study",
       study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n",
                  "speed_jitter_kmh = { distribution = \"uniform\", min = -100, max = 0, quantum = 200 }\n"),
       "variability.speed_jitter_kmh", "-56", ""},
      {"StudyQuantisedPayload", "study",
       study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n",
                  "payload = { distribution = \"uniform\", min = 0.4, max = 1.0, quantum = 1.0 }\n"),
       "variability.payload.quantum", "(line 8)", ""},
      {"StudyQuantisedStiffness", "study",
       study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n", "bridge_stiffness = { value = 0.4, quantum = 1 }\n"),
       "variability.bridge_stiffness.quantum", "(line 8)", ""},
      // Control characters in a name break scenarios.csv's rows for CSV readers.
      {"StudyCarriageReturnInName", "study", study_file() + "[[grid.damage]]\nname = \"bad\\rname\"\n", "grid.damage[2].name",
       "(line 13)", ""},
      {"StudyNulInName", "study", study_file() + "[[grid.damage]]\nname = \"bad\\u0000\"\n", "grid.damage[2].name", "(line 13)", ""},
      // "known keys here" lists what the section takes, whoever reads it, and nothing a study refuses.
      {"StudyUnknownVariabilityKey", "study", study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n", "foo = 1\n"),
       "known keys here: bridge_stiffness, payload, speed_jitter_kmh", "(line 8)", ""},
      {"StudyUnknownGridKey", "study", "[study]\nseed = 1\n[grid]\nspeeds_kmh = [144]\nfoo = 1\n[[grid.damage]]\nname = \"h\"\n",
       "known keys here: damage, speeds_kmh, track_classes", "(line 5)", ""},
      {"StudyUnknownDamageCaseKey", "study", study_file() + "[[grid.damage]]\nname = \"d\"\nfoo = 1\n",
       "known keys here: count, name, regions", "(line 14)", ""},
      {"StudyUnknownFeaturesKey", "study", study_file() + "[features]\nfoo = 1\n",
       "known keys here: car, channel, dct, drop_zero_coefficient, filters, fixed_window, fmax, frames, mel, nfft, noise, "
       "noise_pairing, overlap\n",
       "(line 13)", "noise_seed"},
      {"StudyUnknownFeatureVariantKey", "study", study_file() + "[[features]]\nname = \"a\"\nfoo = 1\n",
       "known keys here: car, channel, dct, drop_zero_coefficient, filters, fixed_window, fmax, frames, mel, name, nfft, "
       "noise, noise_pairing, overlap\n",
       "(line 14)", "framing"},
      {"SimulateUnknownFeaturesKey", "simulate", simulate_file() + "[features]\nfoo = 1\n",
       "known keys here: car, channel, dct, drop_zero_coefficient, enabled, filters, fixed_window, fmax, frames, framing, "
       "hop, mel, nfft, noise, noise_crossing, noise_sample, noise_scenario, noise_seed, noise_substream, overlap, "
       "reference, start, window\n",
       "(line 11)", ""},
      {"StudyUnknownAssessmentKey", "study", study_file() + "[assessment]\nfoo = 1\n",
       "known keys here: average, crossings, payload_window, reference_crossings, speed_window_kmh\n", "(line 13)", ""},
      {"StudyUnknownScoresKey", "study", study_file() + "[scores]\nfoo = 1\n",
       "known keys here: joint_order, kinds, payload_error_sd, pca_variance, shrinkage, training_crossings\n", "(line 13)",
       ""},
      // The model sections a study shares with simulate list none of the keys a study refuses there.
      {"StudyUnknownVehicleKey", "study", study_file("", "[vehicle]\ncars = 1\nfoo = 1\n[track]\nmodel = \"none\"\n"),
       "unknown key 'vehicle.foo'", "(line 10)", "speed_kmh"},
      {"StudyUnknownTrackKey", "study", study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\nfoo = 1\n"),
       "unknown key 'track.foo'", "(line 12)", "irregularity"},
      {"StudyUnknownBridgeKey", "study", study_file() + "[bridge]\nfoo = 1\n", "known keys here: EI, damping_modes,",
       "(line 13)", "damage"},
      // Malformed TOML is described without the TOML library's function names.
      {"StudyTableTwice", "study", study_file() + "[study]\nx = 1\n", "table (\"study\") already exists", "", "toml::"},
      {"SimulateKeyTwice", "simulate", simulate_file("duration = 0.05\nduration = 0.1\n"),
       "value (\"duration\") already exists", "", "toml::"},
      // A crawling speed is the speed's fault (or the jitter's), not study.dt's or features.window's.
      {"StudyCrawlingSpeed", "study", crawling, "key 'grid.speeds_kmh' (line 4)", "every speed must be at least 0.3776 km/h",
       "key 'study.dt'"},
      {"StudyCrawlingSpeedWithJitter", "study",
       crawling + "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n",
       "key 'grid.speeds_kmh' (line 4)", "every speed must be at least 0.3776 km/h", "features.window"},
      {"StudyJitterBeyondTheStepBound", "study",
       std::string(crawling).replace(crawling.find("0.001"), 5, "1") +
           "[variability]\nspeed_jitter_kmh = { distribution = \"uniform\", min = -0.8, max = 0 }\n",
       "key 'variability.speed_jitter_kmh' (line 12)",
       "the jitter's lowest draw (quantisation included) must be at least -0.6224 km/h with the lowest grid speed 1 km/h",
       "key 'study.dt'"},
      {"StudyJitterBelowZero", "study",
       std::string(crawling).replace(crawling.find("0.001"), 5, "5") +
           "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 1.0 }\n",
       "key 'variability.speed_jitter_kmh' (line 12)", "must be above -5 km/h", "features"},
      // A fixed region off the span: the region's key and line, not only the damage case.
      {"StudyRegionOutsideSpan", "study",
       study_file() + "[[grid.damage]]\nname = \"off\"\nregions = [{ position = 100.0, severity = 0.2 }]\n",
       "grid.damage[2].regions[1].position", "(line 14)", ""},
      {"StudyBadVariabilityType", "study", study_file("", "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n", "payload = \"x\"\n"),
       "variability.payload", "(line 8)", ""},
  };
}

class CliBadInputs : public driveby::test::ScratchDirTest {
 protected:
  CliBadInputs() : ScratchDirTest("cli_bad_") {}
};

}  // namespace

TEST_F(CliBadInputs, EveryCaseIsRefusedNamingItsKey) {
  for (const auto& c : cases()) {
    SCOPED_TRACE(c.name);
    const fs::path cfg = driveby::test::write_file(dir_, c.name + ".toml", c.text);
    // An earlier run's results: a refused run must neither add nor remove anything.
    const fs::path out = dir_ / ("out_" + c.name);
    if (c.command == "simulate") {
      fs::create_directories(out);
      driveby::test::write_file(out, "response.csv", "t\n0\n");
      driveby::test::write_file(out, "run.json", "{}\n");
    }
    const auto t0 = std::chrono::steady_clock::now();
    const CommandResult r = driveby::test::run_driveby(c.command + " " + cfg.string() + " --out " + out.string() + " --quiet", dir_);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(r.code, c.code) << r.err;
    EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << "must name the file: " << r.err;
    EXPECT_NE(r.err.find(c.key), std::string::npos) << "must name '" << c.key << "': " << r.err;
    if (!c.line.empty()) {
      EXPECT_NE(r.err.find(c.line), std::string::npos) << "must show '" << c.line << "': " << r.err;
    }
    if (!c.absent.empty()) {
      EXPECT_EQ(r.err.find(c.absent), std::string::npos) << "must not hold '" << c.absent << "': " << r.err;
    }
    EXPECT_EQ(r.err.find("error:"), r.err.rfind("error:")) << "one message: " << r.err;
    EXPECT_LT(r.err.size(), 1000u) << "a short message: " << r.err.substr(0, 300);
    EXPECT_LT(seconds, 10.0) << "refused at once";
    if (c.command == "simulate") {
      EXPECT_EQ(slurp(out / "response.csv"), "t\n0\n");
      EXPECT_EQ(slurp(out / "run.json"), "{}\n");
      EXPECT_FALSE(fs::exists(out / "mfcc.csv"));
    } else {
      EXPECT_FALSE(fs::exists(out)) << "nothing may be written for a bad study file";
    }
  }
}

TEST_F(CliBadInputs, ADirectoryIsNotAConfigurationFile) {
  for (const std::string command : {"simulate", "study"}) {
    const CommandResult r =
        driveby::test::run_driveby(command + " " + dir_.string() + " --out " + (dir_ / "out").string(), dir_);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(dir_.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "out"));
  }
}

TEST_F(CliBadInputs, ResumeNeedsAStudyToContinue) {
  const fs::path cfg = driveby::test::write_file(dir_, "s.toml", study_file());
  const fs::path missing = dir_ / "missing", empty = dir_ / "empty";
  fs::create_directories(empty);
  for (const fs::path& out : {missing, empty}) {
    const CommandResult r = driveby::test::run_driveby("study " + cfg.string() + " --out " + out.string() + " --resume", dir_);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(out.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(missing));
  EXPECT_TRUE(fs::is_empty(empty));
}

// The slowest speed a study message allows is the step bound's own: a
// crossing of T s at v km/h covers a fixed distance, so at most 2,000,000
// steps of dt allow v T / (2e6 dt), rounded up (4 significant digits).
TEST_F(CliBadInputs, TheSlowestSpeedNamedIsTheStepBound) {
  for (const std::string dt : {"0.0005", "0.002"}) {
    const fs::path cfg = driveby::test::write_file(
        dir_, "slow.toml",
        "[study]\nseed = 1\ndt = " + dt + "\n[grid]\nspeeds_kmh = [0.05]\n[[grid.damage]]\nname = \"healthy\"\n"
        "[vehicle]\ncars = 1\n[track]\nmodel = \"none\"\n");
    const CommandResult r = driveby::test::run_driveby("study " + cfg.string() + " --out " + (dir_ / "o").string(), dir_);
    ASSERT_EQ(r.code, 2) << r.err;
    double T = 0, v = 0, steps = 0, step = 0, v_min = 0;
    const std::size_t at = r.err.find("a crossing of "), least = r.err.find("at least ");
    ASSERT_NE(at, std::string::npos) << r.err;
    ASSERT_NE(least, std::string::npos) << r.err;
    ASSERT_EQ(std::sscanf(r.err.c_str() + at, "a crossing of %lf s at %lf km/h takes %lf steps of %lf s", &T, &v, &steps,
                          &step),
              4)
        << r.err;
    ASSERT_EQ(std::sscanf(r.err.c_str() + least, "at least %lf km/h", &v_min), 1) << r.err;
    EXPECT_DOUBLE_EQ(step, std::stod(dt));
    EXPECT_DOUBLE_EQ(v, 0.05);
    const double bound = v * T / (2e6 * step);
    EXPECT_GE(v_min, bound * (1 - 1e-6)) << r.err;  // T is printed to 6 digits
    EXPECT_LE(v_min, bound * (1 + 1e-3)) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "o"));
  }
}
