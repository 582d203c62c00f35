// Feature hygiene: Eq. 7's last coefficient (k = N_f - 2) is zero in exact
// arithmetic and only rounding residue in floating point, and
// drop_zero_coefficient leaves it out without touching the others; a fixed
// bridge-framing window keeps its length at every speed, its frames still
// centred on the bridge positions.
#include "kernels/signal/signal.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <vector>

namespace sig = driveby::signal;

namespace {

std::vector<double> noise(std::size_t n, unsigned seed) {
  std::mt19937_64 g(seed);
  std::normal_distribution<double> z;
  std::vector<double> v(n);
  for (double& x : v) x = z(g);
  return v;
}

}  // namespace

TEST(SignalHygiene, PaperDctLastRowIsZeroInExactArithmetic) {
  // cos(pi/M (i + 1/2) M) = cos(pi (i + 1/2)) = 0 for every i. In doubles the
  // argument is off by pi (i + 1/2) (delta + 3/2 eps) (delta ~ 0.18 eps:
  // pi's own rounding; three roundings of the products and the quotient),
  // and cos has slope 1 there: |entry| <= 2 (i + 1) pi eps.
  const double eps = std::numeric_limits<double>::epsilon();
  for (std::size_t M : {std::size_t{48}, std::size_t{18}, std::size_t{2}}) {
    const sig::CepstralTransform t(M, sig::DctType::paper);
    for (std::size_t i = 0; i < M; ++i)
      EXPECT_LE(std::abs(t(M - 1, i)), 2.0 * static_cast<double>(i + 1) * std::numbers::pi * eps) << M << " " << i;
    // The other rows are not near zero: row k = M - 1 has |cos| >= sin(pi / (2M)) somewhere.
    double big = 0.0;
    for (std::size_t i = 0; i < M; ++i) big = std::max(big, std::abs(t(M - 2, i)));
    EXPECT_GT(big, 0.5);
  }
}

TEST(SignalHygiene, LastPaperCoefficientIsRoundingResidueOfTheLogEnergies) {
  const double fs = 1000.0;
  const std::size_t W = 230;
  sig::MfccOptions o;  // the paper's bank: 50 points, 48 filters
  const sig::MfccExtractor ex(fs, W, o);
  ASSERT_EQ(ex.coefficients(), 48u);
  auto ws = ex.make_workspace();
  std::vector<double> c(ex.coefficients());
  const double eps = std::numeric_limits<double>::epsilon();
  for (unsigned seed = 1; seed <= 8; ++seed) {
    const auto a = noise(W, seed);
    ex.compute(a, ws, c);
    double mag = 0.0, rms = 0.0;
    for (double L : ws.log_energies()) mag += std::abs(L);
    for (std::size_t k = 0; k + 1 < c.size(); ++k) rms += c[k] * c[k];
    rms = std::sqrt(rms / static_cast<double>(c.size() - 1));
    // |c_48| = |sum_i L_i C(48, i)| <= sum_i |L_i| 2 x 48 pi eps (above; the
    // sum's own rounding adds a relative 48 eps), and the others are O(1).
    EXPECT_LE(std::abs(c.back()), 2.0 * 48.0 * std::numbers::pi * eps * mag * (1.0 + 1e-12)) << seed;
    EXPECT_LT(std::abs(c.back()), 1e-10 * rms) << seed;
  }
}

TEST(SignalHygiene, DropZeroLeavesTheOtherCoefficientsBitForBit) {
  const double fs = 1000.0;
  const std::size_t W = 230;
  sig::MfccOptions keep, drop;
  drop.drop_zero = true;
  EXPECT_EQ(sig::coefficient_count(keep), 48u);
  EXPECT_EQ(sig::coefficient_count(drop), 47u);
  const sig::MfccExtractor a(fs, W, keep), b(fs, W, drop);
  ASSERT_EQ(b.coefficients(), 47u);
  EXPECT_EQ(sig::coefficient_names(b).back(), "k47");
  auto wa = a.make_workspace(), wb = b.make_workspace();
  std::vector<double> ca(48), cb(47);
  const auto x = noise(W, 42);
  a.compute(x, wa, ca);
  b.compute(x, wb, cb);
  EXPECT_EQ(std::memcmp(ca.data(), cb.data(), 47 * sizeof(double)), 0);
  // Eq. 9 hardly sees it (its square is ~1e-28 of sum u_k^2): the DI with and
  // without it agree to rounding, so dropping it is for the standardised
  // scores, which divide by its variance (~1e-28) and would blow it up.
  std::vector<double> da(48), db(47);
  const auto y = noise(W, 43);
  a.compute(y, wa, da);
  b.compute(y, wb, db);
  const double di_keep = sig::damage_index(ca, da), di_drop = sig::damage_index(cb, db);
  EXPECT_NEAR(di_drop, di_keep, 1e-14 * di_keep);
  // The orthonormal DCT has no zero row: nothing to drop, the options refuse it.
  sig::FeatureOptions f;
  f.mfcc.drop_zero = true;
  f.mfcc.dct = sig::DctType::ortho;
  driveby::Problem p;
  EXPECT_FALSE(f.IsValid(&p));
  EXPECT_EQ(p.key, "drop_zero_coefficient");
  f.mfcc.dct = sig::DctType::paper;
  f.mfcc.n_points = 3;  // one filter: its one coefficient is the zero one
  EXPECT_FALSE(f.IsValid(&p));
  EXPECT_EQ(p.key, "drop_zero_coefficient");
  f.mfcc.n_points = 4;
  EXPECT_TRUE(f.IsValid(&p)) << p.what;
}

TEST(SignalHygiene, FixedWindowKeepsItsLengthAtEverySpeed) {
  // 45 m at 141..147 km/h, 1 kHz: the paper's window, round(hop 64/30), steps
  // by a sample every ~0.6 km/h; a fixed one does not, and its frames stay
  // centred on t0 + j (t1 - t0)/(F - 1) within half a sample.
  const double fs = 1000.0, L = 45.0;
  const std::size_t n = 5000, F = 22;
  std::set<std::size_t> paper_windows;
  for (double kmh = 141.0; kmh <= 147.0; kmh += 0.25) {
    const double v = kmh / 3.6, t0 = 0.5, t1 = t0 + L / v;
    sig::BridgeFramingOptions o;
    o.frames = F;
    const auto paper = sig::bridge_aligned_framing(fs, t0, t1, L, n, o);
    const double hop = (t1 - t0) / static_cast<double>(F - 1) * fs;
    EXPECT_EQ(paper.framing.window, static_cast<std::size_t>(std::llround(hop * 64.0 / 30.0)));
    paper_windows.insert(paper.framing.window);
    o.window = 230;
    const auto fixed = sig::bridge_aligned_framing(fs, t0, t1, L, n, o);
    EXPECT_EQ(fixed.framing.window, 230u);
    for (std::size_t j = 0; j < F; ++j) {
      EXPECT_LE(std::abs(fixed.t_center[j] - (t0 + static_cast<double>(j) * (t1 - t0) / (F - 1))), 0.5 / fs + 1e-12);
      EXPECT_EQ(fixed.position[j], static_cast<double>(j) * L / static_cast<double>(F - 1));
    }
  }
  EXPECT_GE(paper_windows.size(), 5u);  // what the fixed window removes
  sig::FeatureOptions f;
  f.fixed_window = 1;
  driveby::Problem p;
  EXPECT_FALSE(f.IsValid(&p));
  EXPECT_EQ(p.key, "fixed_window");
}
