// load_study_config (apps/config/study_config.hpp): a damage region without
// a position sits at mid-span of the study's own bridge (docs/studies.md),
// whatever span [bridge] sets.
#include "apps/config/study_config.hpp"

#include "apps/common/input_error.hpp"
#include "apps/config/toml_reader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace driveby;

namespace {

app::StudyConfig study_on_span(const std::string& bridge) {
  const fs::path p = fs::temp_directory_path() / ("driveby_study_config_" + std::to_string(::getpid()) + ".toml");
  std::ofstream(p) << "[study]\nseed = 7\nsamples = 1\n"
                      "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n[[grid.damage]]\nname = \"healthy\"\n"
                      "[[grid.damage]]\nname = \"d25\"\nregions = [{ severity = 0.25 }]\n"
                      "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n"
                   << bridge;
  app::StudyConfig c = app::load_study_config(p);
  fs::remove(p);
  return c;
}

}  // namespace

TEST(AppStudyConfig, ARegionWithoutAPositionIsAtMidSpanOfTheStudysBridge) {
  for (double span : {15.0, 60.0}) {
    const app::StudyConfig c = study_on_span("[bridge]\nspan = " + std::to_string(span) + "\n");
    ASSERT_EQ(c.study.model.bridge.span, span);
    ASSERT_EQ(c.study.damage.size(), 2u);
    ASSERT_EQ(c.study.damage[1].regions.size(), 1u);
    EXPECT_EQ(c.study.damage[1].regions[0].position, span / 2) << "span " << span;
  }
  // Without [bridge] span: the default bridge's middle.
  const app::StudyConfig d = study_on_span("");
  EXPECT_EQ(d.study.damage[1].regions[0].position, d.study.model.bridge.span / 2);
}

namespace {

/// load_study_config's message for `text` read as the file "s.toml", or "".
std::string refusal(const std::string& text) {
  try {
    (void)app::load_study_config(app::parse_toml_text(text, "s.toml"), "s.toml");
  } catch (const app::InputError& e) {
    return e.what();
  }
  return "";
}

/// A study whose second damage case has one region, its keys on lines 12-14.
std::string study_with_region(const std::string& position, const std::string& length, const std::string& severity) {
  return "[study]\nseed = 7\nsamples = 1\n"                                          // lines 1-3
         "[grid]\nspeeds_kmh = [144]\ntrack_classes = [\"none\"]\n"                  // 4-6
         "[[grid.damage]]\nname = \"healthy\"\n[[grid.damage]]\nname = \"d\"\n"      // 7-10
         "[[grid.damage.regions]]\nposition = " + position + "\nlength = " + length +  // 11-13
         "\nseverity = " + severity + "\n"                                            // 14
         "[vehicle]\nmodel = \"car10\"\ncars = 1\n[track]\nmodel = \"none\"\n";
}

}  // namespace

// The key of a region's problem is carried from the check that found it
// (DamageCase::IsValidFor for a drawn region, the model's ModelParams::IsValid
// through check_study for a fixed one) to the line of the file that set it.
TEST(AppStudyConfig, ARegionsProblemPointsAtTheLineOfItsKey) {
  ASSERT_EQ(refusal(study_with_region("22.5", "1.2", "0.2")), "");
  // A drawn severity that can reach 1.2: the line of severity, not of the region or the case.
  const std::string drawn =
      refusal(study_with_region("22.5", "1.2", "{ distribution = \"uniform\", min = 0.5, max = 1.2 }"));
  EXPECT_EQ(drawn.rfind("s.toml: key 'grid.damage[2].regions[1].severity' (line 14): ", 0), 0u) << drawn;
  EXPECT_NE(drawn.find("every draw must lie in [0, 1)"), std::string::npos) << drawn;
  // A fixed region between two element centres (mesh 0.6 m: 22.2 m is a node): the line of length.
  const std::string fixed = refusal(study_with_region("22.2", "0.1", "0.2"));
  EXPECT_EQ(fixed.rfind("s.toml: key 'grid.damage[2].regions[1].length' (line 13): region holds no bridge element "
                        "centre",
                        0),
            0u)
      << fixed;
}

// The model holds the regions of severity > 0 only: a region after one of
// severity 0 is still named by its own index (and line) in the case.
TEST(AppStudyConfig, ARegionAfterAnEmptyOneIsNamedByItsOwnIndex) {
  std::string text = study_with_region("22.5", "1.2", "0.0");
  text.insert(text.find("[vehicle]"), "[[grid.damage.regions]]\nposition = 22.2\nlength = 0.1\nseverity = 0.2\n");
  const std::string why = refusal(text);  // the second region's length is on line 17
  EXPECT_EQ(why.rfind("s.toml: key 'grid.damage[2].regions[2].length' (line 17): ", 0), 0u) << why;
}
