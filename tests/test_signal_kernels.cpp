// Signal kernels: filter bank, Eq. 7, MFCC pipeline, DI (Eq. 9), framing, noise.
#include "kernels/signal/signal.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <thread>
#include <vector>

namespace sig = driveby::signal;
using driveby::random::Purpose;
using driveby::random::StreamId;
using std::numbers::pi;

namespace {

std::vector<double> tone(std::size_t n, double fs, double f, double amp = 1.0, double phase = 0.3) {
  std::vector<double> a(n);
  for (std::size_t i = 0; i < n; ++i) a[i] = amp * std::sin(2 * pi * f * static_cast<double>(i) / fs + phase);
  return a;
}

std::vector<double> white(std::size_t n, std::uint64_t seed, double sd = 1.0) {
  const driveby::random::Stream s(StreamId{seed, Purpose::measurement_noise, 9, 9, 9});
  std::vector<double> a(n);
  for (std::size_t i = 0; i < n; ++i) a[i] = sd * s.normal(i);
  return a;
}

std::size_t argmax(std::span<const double> v) {
  return static_cast<std::size_t>(std::max_element(v.begin(), v.end()) - v.begin());
}

}  // namespace

// ------------------------------------------------------------ filter bank

TEST(SignalFilterBank, PointsFollowAdaptedMelExactly) {
  const auto p = sig::mel_points(50, 0.0, 60.0, sig::MelScale::adapted);
  ASSERT_EQ(p.size(), 50u);
  const double mmax = 5.0 * std::log(1.0 + 60.0 / 5.0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double m_expected = static_cast<double>(i) * mmax / 49.0;
    // Independent inverse of Eq. 5 with exp (the kernel uses expm1): both are
    // correctly rounded to a few ulp, so 1e-12 relative is ample and fails
    // for any other scale or spacing.
    const double f_expected = 5.0 * (std::exp(m_expected / 5.0) - 1.0);
    EXPECT_NEAR(p[i], f_expected, 1e-12 * std::max(1.0, f_expected)) << i;
    EXPECT_NEAR(5.0 * std::log(1.0 + p[i] / 5.0), m_expected, 1e-12) << i;
  }
  EXPECT_EQ(p.front(), 0.0);
  EXPECT_EQ(p.back(), 60.0);
  // Eq. 5 bunches points at low frequency: spacing grows monotonically.
  for (std::size_t i = 2; i < p.size(); ++i) EXPECT_GT(p[i] - p[i - 1], p[i - 1] - p[i - 2]);
}

TEST(SignalFilterBank, PointsFollowStandardMelEquation4) {
  const auto p = sig::mel_points(20, 0.0, 60.0, sig::MelScale::standard);
  const double mmax = 1127.0 * std::log(1.0 + 60.0 / 700.0);
  for (std::size_t i = 0; i < p.size(); ++i)
    EXPECT_NEAR(1127.0 * std::log(1.0 + p[i] / 700.0), static_cast<double>(i) * mmax / 19.0, 1e-10) << i;
}

TEST(SignalFilterBank, WeightsAreTrianglesAtExactBinFrequencies) {
  const double fs = 2000;
  const std::size_t nfft = 2048;
  const sig::FilterBank bank(50, 0.0, 60.0, sig::MelScale::adapted, fs, nfft);
  ASSERT_EQ(bank.filters(), 48u);
  // At the paper's 2^11 and fs = 2 kHz (0.98 Hz bins) the narrowest low
  // triangles (0 .. 0.55 Hz, ...) hold no bin: exactly filters n = 2, 3, 6, 11.
  EXPECT_EQ(bank.empty_filters(), (std::vector<std::size_t>{0, 1, 4, 9}));
  const auto& p = bank.points();
  for (std::size_t i = 0; i < bank.filters(); ++i) {
    for (std::size_t k = 0; k <= nfft / 2; ++k) {
      const double f = static_cast<double>(k) * fs / static_cast<double>(nfft);
      double w = 0.0;  // literal triangle f_{n-1}, f_n, f_{n+1}, n = i + 2
      if (f > p[i] && f <= p[i + 1]) w = (f - p[i]) / (p[i + 1] - p[i]);
      else if (f > p[i + 1] && f < p[i + 2]) w = (p[i + 2] - f) / (p[i + 2] - p[i + 1]);
      EXPECT_NEAR(bank.weight(i, k), w, 1e-15) << "filter " << i << " bin " << k;
    }
  }
  EXPECT_LE(bank.bins_used(), static_cast<std::size_t>(60.0 / (fs / nfft)) + 2);
}

TEST(SignalFilterBank, PartitionOfUnityBetweenSecondAndSecondToLastCentre) {
  for (auto scale : {sig::MelScale::adapted, sig::MelScale::standard}) {
    const double fs = 2000;
    const std::size_t nfft = 8192;
    const sig::FilterBank bank(50, 0.0, 60.0, scale, fs, nfft);
    const auto& p = bank.points();
    std::size_t checked = 0;
    for (std::size_t k = 0; k <= nfft / 2; ++k) {
      const double f = static_cast<double>(k) * fs / static_cast<double>(nfft);
      double s = 0.0;
      for (std::size_t i = 0; i < bank.filters(); ++i) s += bank.weight(i, k);
      if (f >= p[1] && f <= p[p.size() - 2]) {
        EXPECT_NEAR(s, 1.0, 1e-12) << f;  // two linear edges summing to 1: rounding only
        ++checked;
      } else {
        EXPECT_LT(s, 1.0 + 1e-12) << f;
      }
    }
    EXPECT_GT(checked, 100u);
  }
}

TEST(SignalFilterBank, DefaultNfftIsSmallestSufficientPowerOfTwo) {
  sig::MfccOptions o;
  // fs = 2 kHz: the first triangle spans 0 .. 0.552 Hz, so 2^11 (0.977 Hz
  // bins) is not enough and 2^12 (0.488 Hz) is.
  EXPECT_FALSE(sig::every_filter_has_bin(50, 0, 60, sig::MelScale::adapted, 2000, 2048));
  EXPECT_EQ(sig::default_n_fft(2000, 229, o), 4096u);
  EXPECT_EQ(sig::default_n_fft(2000, 5000, o), 8192u);  // >= window
  // Coarser bank (20 points): 2^11 suffices, and the floor 2048 applies.
  o.n_points = 20;
  EXPECT_EQ(sig::default_n_fft(2000, 229, o), 2048u);
  EXPECT_EQ(sig::default_n_fft(200, 229, o), 2048u);
  o.n_points = 50;
  // Minimality at another rate: the next smaller power of two fails.
  const std::size_t n = sig::default_n_fft(50000, 229, o);
  EXPECT_TRUE(sig::every_filter_has_bin(50, 0, 60, sig::MelScale::adapted, 50000, n));
  EXPECT_FALSE(sig::every_filter_has_bin(50, 0, 60, sig::MelScale::adapted, 50000, n / 2));
  EXPECT_EQ(n, 131072u);
  // Many points: the narrowest triangle shrinks, n_fft grows.
  o.n_points = 400;
  const std::size_t n400 = sig::default_n_fft(2000, 229, o);
  EXPECT_GT(n400, 2048u);
  EXPECT_FALSE(sig::every_filter_has_bin(400, 0, 60, sig::MelScale::adapted, 2000, n400 / 2));
}

// ------------------------------------------------------------ extractor

TEST(SignalMfcc, PureToneLandsInItsFilter) {
  const double fs = 2000;
  const std::size_t W = 8000;
  for (auto scale : {sig::MelScale::adapted, sig::MelScale::standard}) {
    sig::MfccOptions o;
    o.mel = scale;
    const sig::MfccExtractor ex(fs, W, o);
    auto ws = ex.make_workspace();
    std::vector<double> c(ex.coefficients());
    const auto& p = ex.filter_bank().points();
    for (std::size_t i = 0; i < ex.filter_bank().filters(); ++i) {
      // Tone at the centre f_n (n = i + 2) and a quarter of the way to f_{n+1}.
      for (double frac : {0.0, 0.25}) {
        const double f0 = p[i + 1] + frac * (p[i + 2] - p[i + 1]);
        ex.compute(tone(W, fs, f0), ws, c);
        EXPECT_EQ(argmax(ws.log_energies()), i) << "f0 = " << f0 << " Hz";
      }
    }
  }
}

TEST(SignalMfcc, FastEq7EqualsLiteralDoubleSum) {
  const double fs = 2000;
  for (auto nf : {std::size_t{50}, std::size_t{20}, std::size_t{3}}) {
    sig::MfccOptions o;
    o.n_points = nf;
    const sig::MfccExtractor ex(fs, 736, o);
    auto ws = ex.make_workspace();
    std::vector<double> c(ex.coefficients());
    const auto a = white(736, 5);
    ex.compute(a, ws, c);
    const auto L = ws.log_energies();
    const std::size_t Nf = nf;
    for (std::size_t k = 1; k <= Nf - 2; ++k) {
      double lit = 0.0, mag = 0.0;
      for (std::size_t n = 2; n <= Nf - 1; ++n) {  // Eq. 7 verbatim, n 1-based
        const double term =
            L[n - 2] * std::cos(pi / static_cast<double>(Nf - 2) * (static_cast<double>(n) - 1.5) * static_cast<double>(k));
        lit += term;
        mag += std::abs(term);
      }
      // Same products, possibly another summation order: error <= M ulp of
      // sum |terms|; 1e-12 relative to that bounds it with margin.
      EXPECT_NEAR(c[k - 1], lit, 1e-12 * std::max(1.0, mag)) << "k = " << k;
    }
  }
}

TEST(SignalMfcc, PipelineMatchesLiteralOracle) {
  // Independent oracle: naive DFT, Hann, triangle weights, ln, Eq. 7.
  const double fs = 2000;
  const std::size_t W = 300;
  const sig::MfccExtractor ex(fs, W, {});
  const std::size_t N = ex.n_fft();
  auto ws = ex.make_workspace();
  const auto a = white(W, 11);
  std::vector<double> c(ex.coefficients());
  ex.compute(a, ws, c);
  const auto p = sig::mel_points(50, 0, 60, sig::MelScale::adapted);
  std::vector<double> L(48, 0.0);
  const std::size_t kmax = static_cast<std::size_t>(60.0 / (fs / N)) + 1;
  for (std::size_t k = 0; k <= kmax; ++k) {
    std::complex<double> X = 0;
    for (std::size_t i = 0; i < W; ++i) {
      const double w = 0.5 * (1 - std::cos(2 * pi * static_cast<double>(i) / static_cast<double>(W - 1)));
      X += a[i] * w * std::polar(1.0, -2 * pi * static_cast<double>(k * i % N) / static_cast<double>(N));
    }
    const double f = static_cast<double>(k) * fs / static_cast<double>(N);
    for (std::size_t i = 0; i < 48; ++i) L[i] += sig::triangle_weight(f, p[i], p[i + 1], p[i + 2]) * std::norm(X);
  }
  for (auto& v : L) v = std::log(v);
  // FFT vs naive DFT differ by rounding (~1e-13 relative in |X|^2); the logs
  // then differ by ~1e-13 absolute and each coefficient sums 48 of them.
  for (std::size_t i = 0; i < 48; ++i) EXPECT_NEAR(ws.log_energies()[i], L[i], 1e-10) << i;
  for (std::size_t k = 1; k <= 48; ++k) {
    double lit = 0;
    for (std::size_t n = 2; n <= 49; ++n) lit += L[n - 2] * std::cos(pi / 48 * (n - 1.5) * static_cast<double>(k));
    EXPECT_NEAR(c[k - 1], lit, 1e-8) << k;
  }
  EXPECT_NEAR(c[47], 0.0, 1e-10);  // row k = N_f - 2 is cos(pi (n - 3/2)) = 0
}

TEST(SignalMfcc, PaperCoefficientsIgnoreSignalGain) {
  // ln(c^2 E) = ln E + 2 ln c for every filter; the k >= 1 rows of Eq. 7 sum
  // to zero, so every coefficient is unchanged. Rounding: |2 ln c| * 48 ulp.
  const double fs = 2000;
  const sig::MfccExtractor ex(fs, 736, {});
  auto ws = ex.make_workspace();
  const auto a = white(736, 3);
  std::vector<double> c1(48), c2(48);
  ex.compute(a, ws, c1);
  for (double gain : {1e-3, 0.5, -2.0, 1e4}) {
    std::vector<double> b(a);
    for (auto& v : b) v *= gain;
    ex.compute(b, ws, c2);
    for (std::size_t k = 0; k < 48; ++k) EXPECT_NEAR(c2[k], c1[k], 1e-11 * (1 + std::abs(c1[k]))) << gain;
  }
  // The ortho DCT keeps the mean in c_0: it moves by sqrt(M) * 2 ln c.
  sig::MfccOptions o;
  o.dct = sig::DctType::ortho;
  const sig::MfccExtractor eo(fs, 736, o);
  auto wo = eo.make_workspace();
  eo.compute(a, wo, c1);
  std::vector<double> b(a);
  for (auto& v : b) v *= 10.0;
  eo.compute(b, wo, c2);
  EXPECT_NEAR(c2[0] - c1[0], std::sqrt(48.0) * 2 * std::log(10.0), 1e-9);
  for (std::size_t k = 1; k < 48; ++k) EXPECT_NEAR(c2[k], c1[k], 1e-10);
}

TEST(SignalMfcc, OrthoTransformIsOrthonormal) {
  const sig::CepstralTransform t(48, sig::DctType::ortho);
  for (std::size_t r = 0; r < 48; ++r)
    for (std::size_t s = 0; s < 48; ++s) {
      double dot = 0;
      for (std::size_t i = 0; i < 48; ++i) dot += t(r, i) * t(s, i);
      EXPECT_NEAR(dot, r == s ? 1.0 : 0.0, 1e-13);
    }
  EXPECT_NEAR(t(0, 5), 1.0 / std::sqrt(48.0), 1e-15);
}

TEST(SignalMfcc, SmallUserNfftWarnsOnceAndFloors) {
  sig::MfccOptions o;
  o.n_fft = 256;  // 7.8 Hz bins: the low triangles hold no bin
  const sig::MfccExtractor ex(2000, 200, o);
  ASSERT_EQ(ex.warnings().size(), 1u);
  EXPECT_NE(ex.warnings()[0].find("n_fft = 256"), std::string::npos);
  EXPECT_NE(ex.warnings()[0].find("4096"), std::string::npos) << ex.warnings()[0];
  auto ws = ex.make_workspace();
  std::vector<double> c(48);
  const auto a = white(200, 1);
  ex.compute(a, ws, c);
  for (double v : c) EXPECT_TRUE(std::isfinite(v));
  for (double v : ws.log_energies()) EXPECT_TRUE(std::isfinite(v));
  EXPECT_GT(ws.floored_count(), 0u);
  // Default n_fft: no warning, nothing floored.
  const sig::MfccExtractor ok(2000, 200, {});
  EXPECT_TRUE(ok.warnings().empty());
  auto w2 = ok.make_workspace();
  ok.compute(a, w2, c);
  EXPECT_EQ(w2.floored_count(), 0u);
}

TEST(SignalMfcc, ValidatesConfiguration) {
  sig::MfccOptions o;
  o.f_max = 1000.5;
  EXPECT_THROW(sig::MfccExtractor(2000, 100, o), std::invalid_argument);
  o.f_max = 1000.0;  // exactly Nyquist is allowed
  EXPECT_NO_THROW(sig::MfccExtractor(2000, 100, o));
  o = {};
  o.n_points = 2;
  EXPECT_THROW(sig::MfccExtractor(2000, 100, o), std::invalid_argument);
  EXPECT_THROW(sig::MfccExtractor(2000, 1, {}), std::invalid_argument);
  EXPECT_THROW(sig::MfccExtractor(0.0, 100, {}), std::invalid_argument);
  o = {};
  o.n_fft = 64;
  EXPECT_THROW(sig::MfccExtractor(2000, 100, o), std::invalid_argument);
  try {
    o = {};
    o.f_max = 2000;
    sig::MfccExtractor(2000, 100, o);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("Nyquist"), std::string::npos);
  }
}

TEST(SignalMfcc, ConcurrentComputeIsBitIdentical) {
  const double fs = 2000;
  const auto a = white(8000, 21);
  const auto fr = sig::covering_framing(a.size());
  const sig::MfccExtractor ex(fs, fr.window, {});
  auto ws = ex.make_workspace();
  Eigen::MatrixXd ref;
  ex.compute(a, fr, ws, ref);
  std::vector<Eigen::MatrixXd> res(4);
  std::vector<std::thread> th;
  for (int t = 0; t < 4; ++t)
    th.emplace_back([&, t] {
      auto w = ex.make_workspace();
      for (int rep = 0; rep < 20; ++rep) ex.compute(a, fr, w, res[static_cast<std::size_t>(t)]);
    });
  for (auto& t : th) t.join();
  for (const auto& r : res) EXPECT_EQ((r - ref).cwiseAbs().maxCoeff(), 0.0);
  // The convenience function gives the same numbers.
  const auto f = sig::extract_mfcc(a, fs, fr);
  EXPECT_EQ((f.coefficients - ref).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(f.coefficients.rows(), 22);
  EXPECT_EQ(f.coefficients.cols(), 48);
  EXPECT_EQ(f.n_fft, 4096u);
}

TEST(SignalMfcc, AnExtractorForAnotherWindowSharesThePlanAndEqualsAFreshOne) {
  // A study's speed jitter gives hundreds of window lengths: each costs its
  // Hann window, not a plan, a bank and a transform (a pipeline that kept
  // one of each per window grew the peak RSS of a 5,000-sample study by 2 MiB).
  const double fs = 2000;
  const auto a = white(8000, 23);
  const sig::MfccExtractor first(fs, 300, {});
  for (std::size_t window : {299u, 301u, 417u, 2048u, 2049u}) {
    const sig::MfccExtractor shared = first.for_window(window);
    const sig::MfccExtractor fresh(fs, window, {});
    EXPECT_EQ(shared.window(), window);
    EXPECT_EQ(shared.n_fft(), fresh.n_fft()) << window;
    EXPECT_EQ(&shared.filter_bank() == &first.filter_bank(), fresh.n_fft() == first.n_fft()) << window;
    EXPECT_EQ(shared.warnings(), fresh.warnings());
    sig::Framing fw;
    fw.window = window;
    fw.hop = 1000;
    fw.count = 5;
    auto ws = shared.make_workspace();
    Eigen::MatrixXd s_out, f_out;
    shared.compute(a, fw, ws, s_out);
    // The workspace of any extractor of the same FFT length serves.
    auto wf = fresh.make_workspace();
    EXPECT_TRUE(fresh.accepts(ws));
    fresh.compute(a, fw, wf, f_out);
    EXPECT_EQ(s_out, f_out) << window;
  }
  EXPECT_EQ(sig::MfccExtractor(fs, 300, {}).for_window(5000).n_fft(), 8192u);
  EXPECT_THROW(first.for_window(1), std::invalid_argument);

  // The pipeline keeps one extractor per window, sharing a bank per FFT length.
  const sig::FeaturePipeline p(fs, sig::FeatureOptions{});
  EXPECT_EQ(&p.extractor(300).filter_bank(), &p.extractor(301).filter_bank());
  EXPECT_EQ(&p.extractor(5000).filter_bank(), &p.extractor(5001).filter_bank());
  EXPECT_NE(&p.extractor(300).filter_bank(), &p.extractor(5000).filter_bank());
  EXPECT_EQ(p.extractor(301).window(), 301u);
}

// ------------------------------------------------------------ damage index

TEST(SignalDamageIndex, ZeroForIdenticalRecords) {
  const auto a = white(8000, 2);
  const auto fr = sig::covering_framing(a.size());
  const auto u = sig::extract_mfcc(a, 2000, fr).coefficients;
  const auto di = sig::damage_index(u, u);
  ASSERT_EQ(di.size(), 22);
  for (Eigen::Index j = 0; j < di.size(); ++j) EXPECT_EQ(di[j], 0.0);
}

TEST(SignalDamageIndex, InvariancesOfEq9) {
  const auto a = white(8000, 2), b = white(8000, 3);
  const auto fr = sig::covering_framing(a.size());
  const auto u = sig::extract_mfcc(a, 2000, fr).coefficients;
  const auto d = sig::extract_mfcc(b, 2000, fr).coefficients;
  const Eigen::VectorXd di = sig::damage_index(u, d);
  for (Eigen::Index j = 0; j < di.size(); ++j) EXPECT_GT(di[j], 0.0);
  // (1) Degree-0 homogeneity in the coefficient vectors: exact up to rounding.
  for (double s : {-3.0, 1e-6, 7.5}) {
    const Eigen::VectorXd ds = sig::damage_index(Eigen::MatrixXd(s * u), Eigen::MatrixXd(s * d));
    for (Eigen::Index j = 0; j < di.size(); ++j) EXPECT_NEAR(ds[j], di[j], 1e-13 * di[j]);
  }
  // (2) Paper DCT: a gain on either record (even different gains) leaves DI
  // unchanged, because the coefficients themselves are gain-free.
  std::vector<double> a2(a), b2(b);
  for (auto& v : a2) v *= 3.0;
  for (auto& v : b2) v *= 0.01;
  const auto u2 = sig::extract_mfcc(a2, 2000, fr).coefficients;
  const auto d2 = sig::extract_mfcc(b2, 2000, fr).coefficients;
  const Eigen::VectorXd dg = sig::damage_index(u2, d2);
  for (Eigen::Index j = 0; j < di.size(); ++j) EXPECT_NEAR(dg[j], di[j], 1e-10 * di[j]);
  // (3) Not symmetric: the reference norm is in the denominator.
  const Eigen::VectorXd rev = sig::damage_index(d, u);
  EXPECT_GT((rev - di).cwiseAbs().maxCoeff(), 1e-3);
  // (4) Not invariant to scaling only one coefficient vector.
  const Eigen::VectorXd one = sig::damage_index(u, Eigen::MatrixXd(2.0 * d));
  EXPECT_GT((one - di).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(SignalDamageIndex, GrowsMonotonicallyWithAddedToneAmplitude) {
  // Controlled: the base holds low-frequency tones (1-10 Hz) and weak white
  // noise; a 40 Hz tone is added. For A >= 0.01 the tone's spectrum exceeds
  // the base's near 40 Hz by > 40 dB, so the cross term cannot make any
  // filter energy fall as A grows.
  const double fs = 2000;
  const std::size_t n = 8000;
  std::vector<double> base = white(n, 77, 1e-3);
  for (double f : {1.3, 2.1, 4.4, 6.8, 9.5}) {
    const auto t = tone(n, fs, f, 1.0, f);
    for (std::size_t i = 0; i < n; ++i) base[i] += t[i];
  }
  const auto fr = sig::covering_framing(n);
  const auto u = sig::extract_mfcc(base, fs, fr).coefficients;
  Eigen::VectorXd prev = Eigen::VectorXd::Zero(22);
  for (double A : {0.0, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0}) {
    std::vector<double> b(base);
    const auto t = tone(n, fs, 40.0, A);
    for (std::size_t i = 0; i < n; ++i) b[i] += t[i];
    const Eigen::VectorXd di = sig::damage_index(u, sig::extract_mfcc(b, fs, fr).coefficients);
    for (Eigen::Index j = 0; j < 22; ++j) {
      if (A == 0.0) EXPECT_EQ(di[j], 0.0);
      else EXPECT_GT(di[j], prev[j]) << "A = " << A << " frame " << j;
    }
    prev = di;
  }
}

TEST(SignalDamageIndex, SpanVersionAndEdgeCases) {
  const std::vector<double> u{1, 2, 2}, d{1, 2, 0}, z{0, 0, 0};
  EXPECT_DOUBLE_EQ(sig::damage_index(u, d), 2.0 / 3.0);
  EXPECT_EQ(sig::damage_index(z, z), 0.0);
  EXPECT_TRUE(std::isinf(sig::damage_index(z, u)));
  EXPECT_THROW(sig::damage_index(std::vector<double>{1.0}, u), std::invalid_argument);
  EXPECT_THROW(sig::damage_index(Eigen::MatrixXd::Ones(2, 3), Eigen::MatrixXd::Ones(3, 3)), std::invalid_argument);
}

// ------------------------------------------------------------ framing

TEST(SignalFraming, ExplicitFramingCoversTheDocumentedSamples) {
  const auto f = sig::explicit_framing(100, 400, 200, 3, 1000);
  EXPECT_EQ(f.first_sample(0), 100u);
  EXPECT_EQ(f.first_sample(2), 500u);
  EXPECT_EQ(f.end_sample(), 900u);
  EXPECT_DOUBLE_EQ(f.center_time(1, 2000, 1.0), 1.0 + (300 + 199.5) / 2000);
  EXPECT_NO_THROW(sig::explicit_framing(100, 400, 200, 3, 900));
  EXPECT_THROW(sig::explicit_framing(100, 400, 200, 3, 899), std::invalid_argument);
  EXPECT_THROW(sig::explicit_framing(0, 400, 200, 1, 300), std::invalid_argument);
}

TEST(SignalFraming, CoveringFramingHasPaperOverlapAndStaysInside) {
  for (std::size_t n : {8000u, 8001u, 2250u, 100000u}) {
    const auto f = sig::covering_framing(n);
    EXPECT_EQ(f.count, 22u);
    EXPECT_LE(f.end_sample(), n);
    EXPECT_NEAR(static_cast<double>(f.window) / static_cast<double>(f.hop), 64.0 / 30.0, 1.0 / f.hop);
    // Unused samples split evenly: at most ~ one hop + 1 left over in total.
    EXPECT_LE(n - ((f.count - 1) * f.hop + f.window), f.hop + 22);
    EXPECT_LE(std::abs(static_cast<long>(f.start) - static_cast<long>(n - f.end_sample())), 1);
  }
  EXPECT_THROW(sig::covering_framing(20), std::invalid_argument);
}

TEST(SignalFraming, BridgeAlignedCentresAndPositions) {
  // 144 km/h over 45 m: t1 - t0 = 1.125 s; hop 107.14 samples at 2 kHz.
  const double fs = 2000, v = 40, L = 45, t0 = 1.4, t1 = t0 + L / v;
  const std::size_t n = 6000;
  const auto b = sig::bridge_aligned_framing(fs, t0, t1, L, n);
  ASSERT_EQ(b.framing.count, 22u);
  EXPECT_EQ(b.framing.window, static_cast<std::size_t>(std::llround(1.125 / 21 * fs * 64 / 30)));
  for (std::size_t j = 0; j < 22; ++j) {
    EXPECT_NEAR(b.t_nominal[j], t0 + j * (t1 - t0) / 21, 1e-12);
    EXPECT_LE(std::abs(b.t_center[j] - b.t_nominal[j]), 0.5 / fs + 1e-12) << j;
    EXPECT_NEAR(b.position[j], j * L / 21, 1e-12);
    EXPECT_DOUBLE_EQ(b.t_center[j], b.framing.center_time(j, fs));
  }
  EXPECT_DOUBLE_EQ(b.position.back(), L);
  // Overlap 34/64: consecutive starts differ by ~window * 30/64.
  const double hop = static_cast<double>(b.framing.first_sample(21) - b.framing.first_sample(0)) / 21;
  EXPECT_NEAR(hop / b.framing.window, 30.0 / 64.0, 0.01);
  // The frames work with the extractor.
  const auto a = white(n, 4);
  EXPECT_EQ(sig::extract_mfcc(a, fs, b.framing).coefficients.rows(), 22);
  // A record that stops before the last window ends: clear error.
  try {
    sig::bridge_aligned_framing(fs, t0, t1, L, static_cast<std::size_t>(t1 * fs) + 60);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frame 21"), std::string::npos) << e.what();
  }
  EXPECT_THROW(sig::bridge_aligned_framing(fs, 0.0, 1.0, L, n), std::invalid_argument);  // frame 0 before t = 0
  EXPECT_THROW(sig::bridge_aligned_framing(fs, 2.0, 1.0, L, n), std::invalid_argument);
}

// ------------------------------------------------------------ noise

TEST(SignalNoise, ZeroMeanStdProportionalToCleanStdReproducible) {
  const std::size_t n = 200000;
  std::vector<double> clean = tone(n, 2000, 3.0, 2.0);
  for (auto& v : clean) v += 5.0;  // offset: std, not rms, sets the level
  const double sd = sig::population_std(clean);
  EXPECT_NEAR(sd, 2.0 / std::sqrt(2.0), 1e-3);
  const StreamId id{7, Purpose::measurement_noise, 1, 2, 0};
  std::vector<double> a(clean);
  const double sigma = sig::add_measurement_noise(a, 0.05, id);
  EXPECT_DOUBLE_EQ(sigma, 0.05 * sd);
  double m = 0, m2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = a[i] - clean[i];
    m += e;
    m2 += e * e;
  }
  m /= n;
  const double s = std::sqrt(m2 / n - m * m);
  // 5 standard errors: mean sigma/sqrt(n), std sigma/sqrt(2n).
  EXPECT_LT(std::abs(m), 5 * sigma / std::sqrt(double(n)));
  EXPECT_NEAR(s / sigma, 1.0, 5 / std::sqrt(2.0 * n));
  // Same id: bit-identical; noise of sample i = sigma * normal(i).
  std::vector<double> b(clean);
  sig::add_measurement_noise(b, 0.05, id);
  EXPECT_EQ(a, b);
  // Noise of sample i is exactly sigma * normal(i) (odd and even i, and the
  // last sample of an odd-length record).
  const driveby::random::Stream st(id);
  std::vector<double> one(5, 1.0);
  sig::add_measurement_noise(one, 0.05, id);  // std(1,1,1,1,1) = 0: no noise
  EXPECT_EQ(one, std::vector<double>(5, 1.0));
  std::vector<double> odd{0.0, 1.0, 0.0, -1.0, 0.0};  // std = sqrt(0.4)
  const double so = sig::add_measurement_noise(odd, 1.0, id);
  const std::vector<double> ref{0.0, 1.0, 0.0, -1.0, 0.0};
  for (std::size_t i = 0; i < 5; ++i) EXPECT_EQ(odd[i], ref[i] + so * st.normal(i)) << i;
  // Another substream (test crossing): different noise.
  std::vector<double> c(clean);
  sig::add_measurement_noise(c, 0.05, StreamId{7, Purpose::measurement_noise, 1, 2, 1});
  EXPECT_NE(a, c);
  // e = 0 leaves the record alone; e < 0 is rejected.
  std::vector<double> d(clean);
  sig::add_measurement_noise(d, 0.0, id);
  EXPECT_EQ(d, clean);
  EXPECT_THROW(sig::add_measurement_noise(d, -0.1, id), std::invalid_argument);
}

// ------------------------------------------------------------ feature pipeline

TEST(SignalFeaturePipeline, ComputeEqualsNoisePlusExtractorBitForBit) {
  const double fs = 2000.0;
  std::vector<double> clean = tone(6000, fs, 7.0);
  const std::vector<double> w = white(6000, 5, 0.2);
  for (std::size_t i = 0; i < clean.size(); ++i) clean[i] += w[i];
  const sig::Framing framing = sig::covering_framing(clean.size(), 22);
  sig::FeatureOptions o;
  o.noise = 0.05;
  const StreamId id{11, Purpose::measurement_noise, 0, 0, 1};

  std::vector<double> noisy(clean);
  const double sigma = sig::add_measurement_noise(noisy, o.noise, id);
  const sig::MfccExtractor ex(fs, framing.window, o.mfcc);
  auto mws = ex.make_workspace();
  Eigen::MatrixXd by_hand;
  ex.compute(noisy, framing, mws, by_hand);

  const sig::FeaturePipeline p(fs, o);
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd c;
  p.compute(clean, framing, id, ws, c);
  EXPECT_EQ(c, by_hand);
  EXPECT_EQ(ws.noise_std(), sigma);
  EXPECT_EQ(ws.channel_std(), sig::population_std(clean));
  EXPECT_EQ(std::vector<double>(ws.record().begin(), ws.record().end()), noisy);
  // The workspace is reused; the extractor is built once per window.
  EXPECT_EQ(&p.extractor(framing.window), &p.extractor(framing.window));
  Eigen::MatrixXd again;
  p.compute(clean, framing, id, ws, again);
  EXPECT_EQ(again, c);

  // The mel-energy stage: F x (N_f - 2) log energies beside the same coefficients.
  ws.keep_log_energies = true;
  Eigen::MatrixXd c2;
  p.compute(clean, framing, id, ws, c2);
  EXPECT_EQ(c2, c);
  ASSERT_EQ(ws.log_energies().rows(), static_cast<Eigen::Index>(framing.count));
  ASSERT_EQ(ws.log_energies().cols(), 48);
  std::vector<double> row(ex.coefficients());
  const std::size_t last = framing.count - 1;
  ex.compute(std::span<const double>(noisy).subspan(framing.first_sample(last), framing.window), mws, row);
  for (std::size_t n = 0; n < 48; ++n)
    EXPECT_EQ(ws.log_energies()(static_cast<Eigen::Index>(last), static_cast<Eigen::Index>(n)),
              mws.log_energies()[n]);

  // DI: Eq. 9 per frame, zero against itself.
  const Eigen::VectorXd di = sig::FeaturePipeline::damage_index(by_hand, c);
  EXPECT_EQ(di, sig::damage_index(by_hand, c));
  EXPECT_EQ(di.maxCoeff(), 0.0);
}

TEST(SignalFeaturePipeline, OptionsValidateThemselvesNamingTheKey) {
  driveby::Problem p;
  EXPECT_TRUE(sig::FeatureOptions{}.IsValid(&p)) << p.message();
  EXPECT_TRUE(sig::FeatureOptions{}.IsValidFor(2000.0, 229, "r", &p)) << p.message();
  struct Case {
    const char* key;
    void (*set)(sig::FeatureOptions&);
  };
  const Case cases[] = {
      {"filters", [](sig::FeatureOptions& o) { o.mfcc.n_points = 100000; }},
      {"filters", [](sig::FeatureOptions& o) { o.mfcc.n_points = sig::kMaxFilterPoints + 1; }},
      {"filters", [](sig::FeatureOptions& o) { o.mfcc.n_points = 2; }},
      {"nfft", [](sig::FeatureOptions& o) { o.mfcc.n_fft = 4000000000u; }},
      {"fmax", [](sig::FeatureOptions& o) { o.mfcc.f_max = 0.0; }},
      {"noise", [](sig::FeatureOptions& o) { o.noise = 1e300; }},
      {"noise", [](sig::FeatureOptions& o) { o.noise = -0.1; }},
      {"overlap", [](sig::FeatureOptions& o) { o.overlap = 1.0; }},
      {"frames", [](sig::FeatureOptions& o) { o.frames = 1; }},  // bridge needs F >= 2
      {"frames", [](sig::FeatureOptions& o) { o.frames = sig::kMaxFrames + 1; }},
      {"hop", [](sig::FeatureOptions& o) {
         o.framing = sig::FramingKind::explicit_;
         o.hop = 0;
       }},
      {"window", [](sig::FeatureOptions& o) {
         o.framing = sig::FramingKind::explicit_;
         o.window = sig::kMaxFftLength + 1;
       }},
      {"window", [](sig::FeatureOptions& o) { o.framing = sig::FramingKind::explicit_; }},
  };
  for (const auto& c : cases) {
    sig::FeatureOptions o;
    c.set(o);
    p = {};
    EXPECT_FALSE(o.IsValid(&p)) << c.key;
    EXPECT_EQ(p.key, c.key) << p.what;
    EXPECT_FALSE(p.what.empty());
    try {
      sig::FeaturePipeline(2000.0, o);
      ADD_FAILURE() << c.key << ": the pipeline did not throw";
    } catch (const sig::OptionError& e) {
      EXPECT_EQ(e.key(), c.key);
      EXPECT_EQ(std::string(e.what()), p.what);
    }
  }
  // Against a record: Nyquist, n_fft shorter than the window, an FFT length for the bank.
  sig::FeatureOptions o;
  o.mfcc.f_max = 1500.0;
  EXPECT_FALSE(o.IsValidFor(2000.0, 229, "r.csv", &p));
  EXPECT_EQ(p.key, "fmax");
  EXPECT_NE(p.what.find("Nyquist frequency 1000 Hz of r.csv"), std::string::npos) << p.what;
  o = {};
  o.mfcc.n_fft = 128;
  EXPECT_FALSE(o.IsValidFor(2000.0, 229, "r", &p));
  EXPECT_EQ(p.key, "nfft");
  o = {};
  o.mfcc.n_points = sig::kMaxFilterPoints;
  o.mfcc.f_max = 1000.0;
  EXPECT_TRUE(o.IsValidFor(2000.0, 229, "r", &p)) << p.what;
  o.mfcc.f_max = 1e-3;  // 1024 points in 1 mHz: no FFT up to 2^22 resolves them
  EXPECT_FALSE(o.IsValidFor(2000.0, 229, "r", &p));
  EXPECT_EQ(p.key, "filters");
}

// The key a problem carries is the option's own name, the one a [features]
// table sets; an enclosing check prefixes where the options came from.
TEST(SignalFeaturePipeline, AProblemsKeyIsTheTomlKeyAndTakesItsPlaceUnderAPrefix) {
  sig::FeatureOptions o;
  o.overlap = 1.5;
  driveby::Problem p;
  ASSERT_FALSE(o.IsValid(&p));
  EXPECT_EQ(p.key, "overlap");
  EXPECT_EQ(p.what, "1.5: must be in [0, 1)");
  EXPECT_EQ(p.message(), "overlap: 1.5: must be in [0, 1)");
  EXPECT_EQ(p.phrase(), "overlap 1.5: must be in [0, 1)");  // the command line's "--overlap 1.5: ..."
  const driveby::Problem under = p.under("features[1]");
  EXPECT_EQ(under.key, "features[1].overlap");
  EXPECT_EQ(under.what, p.what);
  EXPECT_EQ(p.under("").key, "overlap");
  o = {};
  o.mfcc.f_max = 1500.0;  // above Nyquist of a 2 kHz record
  ASSERT_FALSE(o.IsValidFor(2000.0, 229, "r", &p));
  EXPECT_EQ(p.under("features").key, "features.fmax");
}

TEST(SignalFeaturePipeline, RefusesSamplesBeyondTheBoundAndNeverReturnsNaN) {
  const double fs = 2000.0;
  std::vector<double> a = tone(4000, fs, 7.0);
  const sig::Framing framing = sig::covering_framing(a.size(), 22);
  sig::FeatureOptions o;
  o.noise = 0.0;
  const sig::FeaturePipeline p(fs, o);
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd c;
  // At the bound the FFT's sums stay finite (and Eq. 7 ignores the gain).
  std::vector<double> big(a);
  for (double& x : big) x *= sig::kMaxAbsSample;
  p.compute(big, framing, StreamId{}, ws, c);
  EXPECT_TRUE(c.allFinite());
  a[1234] = 1e200;  // squared inside the FFT: inf, then NaN coefficients
  try {
    p.compute(a, framing, StreamId{}, ws, c);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 1234"), std::string::npos) << e.what();
  }
  a[1234] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.compute(a, framing, StreamId{}, ws, c), std::invalid_argument);
  // The extractor alone refuses what would not fit in memory.
  sig::MfccOptions m;
  m.n_points = 100000;
  EXPECT_THROW(sig::MfccExtractor(fs, 229, m), std::invalid_argument);
  m = {};
  m.n_fft = sig::kMaxFftLength * 2;
  EXPECT_THROW(sig::MfccExtractor(fs, 229, m), std::invalid_argument);
  // A NaN DI is an error, never a value.
  Eigen::MatrixXd u = Eigen::MatrixXd::Ones(2, 3), d = u;
  d(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(sig::FeaturePipeline::damage_index(u, d), std::domain_error);
}
