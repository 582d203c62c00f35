// The number texts of kernels/common/format.hpp: the shortest round-trip
// text that results files and echoed options use, and the readable one of
// messages.
#include "kernels/common/format.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>

namespace {

using driveby::readable_number;
using driveby::shortest_number;

TEST(NumberText, ShortestReadsBackToTheSameBits) {
  // Random bit patterns cover subnormals, huge and tiny exponents; strtod is
  // the independent reader.
  std::mt19937_64 gen(20261222);
  for (int i = 0; i < 20000; ++i) {
    std::uint64_t bits = gen();
    double v;
    std::memcpy(&v, &bits, sizeof v);
    if (!std::isfinite(v)) continue;
    const std::string s = shortest_number(v);
    const double back = std::strtod(s.c_str(), nullptr);
    std::uint64_t back_bits;
    std::memcpy(&back_bits, &back, sizeof back);
    ASSERT_EQ(back_bits, bits) << s;
  }
}

TEST(NumberText, ShortestHasNoSpareDigit) {
  // Decimal fractions that a double holds to 17 digits read back from their
  // own short spelling; a sum that is not 0.3 needs all 17.
  EXPECT_EQ(shortest_number(0.1), "0.1");
  EXPECT_EQ(shortest_number(45.0), "45");
  EXPECT_EQ(shortest_number(1e-5), "1e-05");
  EXPECT_EQ(shortest_number(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(shortest_number(-0.0), "-0");
}

TEST(NumberText, NonFiniteAreSpelledWithoutSign) {
  EXPECT_EQ(shortest_number(std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(shortest_number(-std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(shortest_number(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(shortest_number(-std::numeric_limits<double>::infinity()), "-inf");
}

TEST(NumberText, ReadableKeepsTenDigits) {
  EXPECT_EQ(readable_number(450.0 / 7.0), "64.28571429");
  EXPECT_EQ(readable_number(0.7), "0.7");
}

}  // namespace
