// run.json of `driveby simulate` (apps/simulate/run_json.hpp): what the
// writer writes the reader reads back equal, and a field of the wrong type is
// refused by its key.
#include "apps/simulate/run_json.hpp"

#include <gtest/gtest.h>

namespace app = driveby::app;
using nlohmann::json;

namespace {

app::RunRecord full_run() {
  app::RunRecord r;
  r.channels = std::vector<std::string>{"time", "body_acc"};
  r.config = json{{"simulation", {{"dt", 0.0005}}}};
  r.config_file = "bridge.toml";
  r.crossing_end_time_s = 1.75;
  r.device = "cpu";
  r.dofs = 8192;
  r.driveby_version = "0.1.0";
  r.features = json{{"channel", "body_acc"}, {"fs", 2000.0}};
  r.instruction_set = "avx512 (8 doubles per batch)";
  r.outputs = std::vector<std::string>{"response.csv", "mfcc.csv", "run.json"};
  r.rayleigh = app::RayleighRecord{0.25, 1e-4};
  r.solver = "fast";
  r.steps = 3500;
  r.units = "SI";
  r.wall_seconds = 0.0625;
  return r;
}

}  // namespace

TEST(RunJson, WhatIsWrittenIsReadBackEqual) {
  const app::RunRecord r = full_run();
  app::RunRecord back;
  driveby::Problem p;
  ASSERT_TRUE(app::read_run_record(json::parse(app::to_json(r).dump(2)), &back, &p)) << p.message();
  EXPECT_EQ(back, r);
  const json j = app::to_json(r);
  EXPECT_EQ(j.size(), 15u) << j.dump();
  EXPECT_EQ(j["rayleigh"], json({{"alpha", 0.25}, {"beta", 1e-4}}));
  // A run without features has no features block, and reads back without one.
  app::RunRecord bare = r;
  bare.features.reset();
  ASSERT_TRUE(app::read_run_record(app::to_json(bare), &back, &p)) << p.message();
  EXPECT_FALSE(back.features.has_value());
}

TEST(RunJson, AFieldOfTheWrongTypeIsNamedByItsKey) {
  const json good = app::to_json(full_run());
  const std::pair<const char*, json> cases[] = {
      {"/config_file", 3},        {"/steps", "many"}, {"/dofs", -1},          {"/rayleigh/beta", "x"},
      {"/channels/1", false},     {"/rayleigh", 1.0}, {"/wall_seconds", true}, {"/outputs", "run.json"},
  };
  for (const auto& [pointer, value] : cases) {
    json bad = good;
    bad[json::json_pointer(pointer)] = value;
    driveby::Problem p;
    EXPECT_FALSE(app::read_run_record(bad, nullptr, &p)) << pointer;
    std::string key = std::string(pointer).substr(1);
    for (auto& c : key)
      if (c == '/') c = '.';
    if (key == "channels.1") key = "channels[1]";
    EXPECT_EQ(p.key, key) << p.message();
    EXPECT_NE(p.what.find("must be"), std::string::npos) << p.message();
  }
}
