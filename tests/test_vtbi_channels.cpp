// Several cars recorded from one simulation (vehicle.recorded_cars): the
// instrumented car's columns keep their bytes, a further car's channels are
// bit for bit what the same crossing records with that car instrumented, and
// a car's body-centre times are the closed form of the train's geometry.
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/system.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

namespace vtbi = driveby::vtbi;

namespace {

/// The paper's three-car train on a bare bridge (track none keeps it short).
vtbi::ModelParams bare_train() {
  vtbi::ModelParams m;
  m.track.model = vtbi::TrackModel::none;
  m.vehicle.cars = 3;
  return m;
}

vtbi::CrossingResult run(const vtbi::ModelParams& m) {
  const vtbi::System s(m);
  vtbi::CrossingOptions o;
  return vtbi::simulate_fast(s, driveby::irregularity::Profile{}, o);
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

TEST(VtbiChannels, FurtherCarsAreAppendedAndEqualThatCarInstrumented) {
  vtbi::ModelParams plain = bare_train();
  vtbi::ModelParams more = plain;
  more.vehicle.recorded_cars = {3, 2, 3};  // duplicates recorded once, in car order
  const vtbi::CrossingResult a = run(plain), b = run(more);
  ASSERT_TRUE(a.status.ok && b.status.ok) << a.status.message << b.status.message;
  // The default columns first, unchanged: a study that names no car keeps its bytes.
  ASSERT_GT(b.record.names.size(), a.record.names.size());
  for (std::size_t c = 0; c < a.record.names.size(); ++c) {
    ASSERT_EQ(b.record.names[c], a.record.names[c]);
    EXPECT_TRUE(same_bits(a.record.column(a.record.names[c]), b.record.column(b.record.names[c]))) << a.record.names[c];
  }
  const std::vector<std::string> extra(b.record.names.begin() + static_cast<std::ptrdiff_t>(a.record.names.size()),
                                       b.record.names.end());
  EXPECT_EQ(extra, (std::vector<std::string>{"car2_body_acc", "car2_body_pitch_acc", "car2_front_bogie_acc",
                                             "car2_rear_bogie_acc", "car3_body_acc", "car3_body_pitch_acc",
                                             "car3_front_bogie_acc", "car3_rear_bogie_acc"}));
  // Which car is instrumented changes what is read, not the dynamics: car 3's
  // channels recorded beside car 1's are those of a run instrumenting car 3.
  vtbi::ModelParams third = plain;
  third.vehicle.instrumented_car = 3;
  const vtbi::CrossingResult c = run(third);
  ASSERT_TRUE(c.status.ok);
  for (const char* ch : {"body_acc", "body_pitch_acc", "front_bogie_acc", "rear_bogie_acc"}) {
    EXPECT_TRUE(same_bits(b.record.column(std::string("car3_") + ch), c.record.column(ch))) << ch;
    EXPECT_EQ(vtbi::car_channel(ch, 3, 1), std::string("car3_") + ch);
    EXPECT_EQ(vtbi::car_channel(ch, 1, 1), ch);
    EXPECT_EQ(vtbi::car_channel(ch, 0, 1), ch);
  }
  // Car 3 is not car 1: the channel differs (a test of the test's power).
  EXPECT_FALSE(same_bits(b.record.column("car3_body_acc"), b.record.column("body_acc")));
}

TEST(VtbiChannels, BodyCentreTimesFollowTheTrainGeometry) {
  vtbi::ModelParams m = bare_train();
  m.vehicle.speed = 40.0;
  const vtbi::System s(m);
  const auto& c = m.vehicle.car;
  for (int car = 1; car <= 3; ++car) {
    const double offset = (car - 1) * (c.bogie_spacing + c.adjacent_bogie_spacing) + 0.5 * (c.axle_spacing + c.bogie_spacing);
    EXPECT_DOUBLE_EQ(s.body_centre_time(s.bridge_start(), car), (s.bridge_start() + offset) / 40.0) << car;
  }
  EXPECT_EQ(s.body_centre_time(10.0, 0), s.body_centre_time(10.0, 1));  // 0 = the instrumented car
  // Frames of car 3 are those of car 1 shifted by two car pitches.
  const double fs = 1000.0;
  const std::size_t n = 20000;
  const auto f1 = vtbi::crossing_framing(s, fs, n, {}, 1), f3 = vtbi::crossing_framing(s, fs, n, {}, 3);
  const double shift = 2.0 * (c.bogie_spacing + c.adjacent_bogie_spacing) / 40.0;
  for (std::size_t j = 0; j < f1.t_nominal.size(); ++j) EXPECT_NEAR(f3.t_nominal[j] - f1.t_nominal[j], shift, 1e-12);
}

TEST(VtbiChannels, RecordedCarsOutsideTheTrainAreRefused) {
  vtbi::ModelParams m = bare_train();
  m.vehicle.recorded_cars = {4};
  try {
    vtbi::System::validate(m);
    FAIL() << "car 4 of a 3-car train must be refused";
  } catch (const vtbi::ParameterError& e) {
    EXPECT_EQ(e.key(), "vehicle.recorded_cars");
  }
}
