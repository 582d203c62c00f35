// load_study_config (apps/config/study_config.hpp): a damage region without
// a position sits at mid-span of the study's own bridge (docs/studies.md),
// whatever span [bridge] sets.
#include "apps/config/study_config.hpp"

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
