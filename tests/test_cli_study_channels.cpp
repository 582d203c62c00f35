// Several channels per crossing in a study: [[features]] variants name a
// `car`, every car is recorded from the one simulation, samples.h5 /features
// holds every variant's MFCC and window, and a variant reading car 3 gives
// bit for bit the features of a study that instruments car 3; a fixed window
// keeps its length at every drawn speed; an unknown car or channel exits 2
// naming the key before any crossing runs.
#include "cli_harness.hpp"
#include "hdf5_reader.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace h5 = driveby::test::h5;

namespace {

using driveby::test::CommandResult;

/// Three cars on the bare bridge, one healthy and one damaged case, speed
/// jitter (so the paper's window steps), two test crossings per sample.
std::string study_text(const std::string& features, const std::string& vehicle = "") {
  return "[study]\nseed = 5\nsamples = 3\n"
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"low\"]\n"
         "[[grid.damage]]\nname = \"healthy\"\n"
         "[[grid.damage]]\nname = \"mid25\"\nregions = [{ position = 22.5, length = 1.2, severity = 0.25 }]\n"
         "[variability]\nspeed_jitter_kmh = { distribution = \"normal\", sd = 2.0 }\n"
         "[assessment]\ncrossings = [1, 2]\n" +
         features + "[vehicle]\nmodel = \"car10\"\ncars = 3\n" + vehicle +
         "[track]\nmodel = \"none\"\n[output]\nformat = \"hdf5\"\nfeatures = true\n";
}

class StudyChannels : public driveby::test::ScratchDirTest {
 protected:
  StudyChannels() : ScratchDirTest("study_channels_") {}
  fs::path study(const std::string& text, const std::string& name) {
    const fs::path cfg = write(name + ".toml", text);
    const fs::path out = dir_ / name;
    const CommandResult r =
        driveby::test::run_driveby("study " + cfg.string() + " --out " + out.string() + " --threads 2 --quiet", dir_);
    EXPECT_EQ(r.code, 0) << r.err;
    return out;
  }
};

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

TEST_F(StudyChannels, CarThreeVariantEqualsAStudyInstrumentingCarThree) {
  const std::string common = "noise = 0.02\nframes = 6\n";
  const fs::path both = study(study_text("[[features]]\nname = \"lead\"\n" + common +
                                         "[[features]]\nname = \"trail\"\ncar = 3\n" + common +
                                         "[[features]]\nname = \"bogie\"\ncar = 3\nchannel = \"front_bogie_acc\"\n"
                                         "drop_zero_coefficient = true\n" + common),
                              "both");
  const fs::path third = study(study_text("[features]\n" + common, "instrumented_car = 3\n"), "third");
  const fs::path first = study(study_text("[features]\n" + common), "first");
  const h5::File b(both / "samples.h5"), t(third / "samples.h5"), f(first / "samples.h5");
  ASSERT_TRUE(b.ok() && t.ok() && f.ok());
  // 2 scenarios x 3 samples x 2 test crossings; K = 48, 47 with the zero coefficient dropped.
  EXPECT_EQ(h5::dims(b, "/features/mfcc"), (std::vector<hsize_t>{12, 6, 48}));
  EXPECT_EQ(h5::dims(b, "/features/mfcc_trail"), (std::vector<hsize_t>{12, 6, 48}));
  EXPECT_EQ(h5::dims(b, "/features/mfcc_bogie"), (std::vector<hsize_t>{12, 6, 47}));
  EXPECT_EQ(h5::string_attribute(b, "/features/mfcc_trail", "feature"), std::vector<std::string>{"trail"});
  // The same crossings, noise streams and framing: the same bytes.
  const auto lead = h5::read<double>(b, "/features/mfcc"), trail = h5::read<double>(b, "/features/mfcc_trail");
  EXPECT_TRUE(same_bits(trail, h5::read<double>(t, "/features/mfcc")));
  EXPECT_TRUE(same_bits(lead, h5::read<double>(f, "/features/mfcc")));
  EXPECT_FALSE(same_bits(lead, trail));
  EXPECT_EQ(h5::read<std::uint64_t>(b, "/features/window_trail"), h5::read<std::uint64_t>(t, "/features/window"));
  // The paper's window steps with the drawn speed (sd 2 km/h: several lengths).
  const auto w = h5::read<std::uint64_t>(b, "/features/window");
  EXPECT_GE(std::set<std::uint64_t>(w.begin(), w.end()).size(), 2u);
}

TEST_F(StudyChannels, FixedWindowHasOneLength) {
  const fs::path out = study(study_text("[features]\nnoise = 0.02\nframes = 6\nfixed_window = 500\n"), "fixed");
  const h5::File f(out / "samples.h5");
  ASSERT_TRUE(f.ok());
  const auto w = h5::read<std::uint64_t>(f, "/features/window");
  ASSERT_EQ(w.size(), 12u);
  for (std::uint64_t x : w) EXPECT_EQ(x, 500u);
}

TEST_F(StudyChannels, UnknownCarOrChannelExitsTwoNamingTheKey) {
  const std::string f = "noise = 0.02\nframes = 6\n";
  driveby::test::expect_study_refused(dir_, study_text("[[features]]\nname = \"a\"\n" + f +
                                                       "[[features]]\nname = \"b\"\ncar = 4\n" + f),
                                      "features[2].car", "[1, 3]");
  driveby::test::expect_study_refused(
      dir_, study_text("[[features]]\nname = \"a\"\ncar = 2\nchannel = \"bridge_mid_acc\"\n" + f),
      "features[1].channel", "not a channel of a car");
  driveby::test::expect_study_refused(dir_, study_text("[[features]]\nname = \"a\"\nchannel = \"car3_body_acc\"\n" + f),
                                      "features[1].channel", "car = 3");
  driveby::test::expect_study_refused(dir_, study_text("[features]\nchannel = \"wheel_acc\"\n" + f), "features.channel",
                                      "not a recorded channel");
  driveby::test::expect_study_refused(dir_, study_text("[features]\ncar = 0\n" + f), "features.car");
}
