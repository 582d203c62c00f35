// Track irregularity: Eq. (2) synthesis on a uniform grid by a chirp-z
// (Bluestein) transform, natural-spline resampling of measured profiles,
// C2 taper, cubic Hermite evaluation. See docs/irregularity.md.
#include "kernels/irregularity/profile.hpp"

#include "kernels/fft/planner_lock.hpp"

#include <fftw3.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string>

namespace driveby::irregularity {

namespace {

using cplx = std::complex<double>;
constexpr long double kTwoPiL = 6.283185307179586476925286766559005768L;

// ---------------------------------------------------------------- validation

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("irregularity: " + what);
}

/// "irregularity: options.KEY what" for options that are not valid.
void validate(const SynthesisOptions& o) {
  if (Problem p; !o.IsValid(&p)) throw std::invalid_argument("irregularity: " + p.under("options").phrase());
}

}  // namespace

bool SynthesisOptions::IsValid(Problem* problem) const {
  if (harmonics < 1) return fail(problem, "harmonics", "must be >= 1");
  if (!(std::isfinite(wavelength_min) && wavelength_min > 0.0))
    return fail(problem, "wavelength_min", "must be finite and > 0");
  if (!(std::isfinite(wavelength_max) && wavelength_max > wavelength_min))
    return fail(problem, "wavelength_max", "must be finite and > wavelength_min");
  if (!(std::isfinite(grid_step) && grid_step > 0.0)) return fail(problem, "grid_step", "must be finite and > 0");
  if (!(std::isfinite(taper_length) && taper_length >= 0.0))
    return fail(problem, "taper_length", "must be finite and >= 0");
  return true;
}

namespace {

// Number of grid cells so that the step is <= requested and the grid ends exactly
// at the end of the range. The 1e-9 guard keeps L/h = 10000.000000001 at 10000.
std::int64_t cell_count(double length, double step) {
  const double c = std::ceil(length / step - 1e-9);
  require(c < 1e9, "grid would have more than 1e9 cells (range / grid_step too large)");
  return std::max<std::int64_t>(1, static_cast<std::int64_t>(c));
}

// --------------------------------------------------------------------- taper

// C2 quintic smoothstep w(t) = t^3 (10 - 15 t + 6 t^2), t = (x - x_begin)/T:
// w, w', w'' vanish at t = 0 and w' = w'' = 0 at t = 1, so the tapered profile
// and its first two derivatives are continuous at both ends of the blend.
struct Blend {
  double w, dw, ddw;
};
Blend blend(double dx, double taper) {
  if (taper <= 0.0 || dx >= taper) return {1.0, 0.0, 0.0};
  if (dx <= 0.0) return {0.0, 0.0, 0.0};
  const double t = dx / taper;
  const double s = 1.0 - t;
  return {t * t * t * (10.0 - 15.0 * t + 6.0 * t * t), 30.0 * t * t * s * s / taper,
          60.0 * t * s * (1.0 - 2.0 * t) / (taper * taper)};
}

// Product rule: (r w)' = r' w + r w', (r w)'' = r'' w + 2 r' w' + r w''.
void apply_taper(std::vector<Sample>& nodes, double h, double taper) {
  if (taper <= 0.0) return;
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const double dx = static_cast<double>(k) * h;
    if (dx >= taper) break;
    const Blend b = blend(dx, taper);
    Sample& s = nodes[k];
    const Sample o = s;
    s.r = o.r * b.w;
    s.dr = o.dr * b.w + o.r * b.dw;
    s.ddr = o.ddr * b.w + 2.0 * o.dr * b.dw + o.r * b.ddw;
  }
}

// ---------------------------------------------------------------------- FFTW

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};
using Buffer = std::unique_ptr<cplx[], FftwFree>;
Buffer make_buffer(std::size_t n) {
  auto* p = fftw_alloc_complex(n);
  if (p == nullptr) throw std::bad_alloc();
  return Buffer(reinterpret_cast<cplx*>(p));
}
fftw_complex* as_fftw(cplx* p) { return reinterpret_cast<fftw_complex*>(p); }

// FFTW's planner is not thread-safe; executing a plan on new (equally aligned,
// fftw_malloc'ed) arrays with fftw_execute_dft is. Plans live for the program.
using fft::planner_mutex;

struct Plans {
  fftw_plan forward = nullptr;
  fftw_plan backward = nullptr;
};

// In-place complex plans of length n (FFTW_ESTIMATE: deterministic, no timing).
Plans plans_for(int n) {
  std::lock_guard lock(planner_mutex());
  static std::map<int, Plans> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  Buffer scratch = make_buffer(static_cast<std::size_t>(n));
  Plans p;
  p.forward = fftw_plan_dft_1d(n, as_fftw(scratch.get()), as_fftw(scratch.get()), FFTW_FORWARD,
                               FFTW_ESTIMATE);
  p.backward = fftw_plan_dft_1d(n, as_fftw(scratch.get()), as_fftw(scratch.get()), FFTW_BACKWARD,
                                FFTW_ESTIMATE);
  if (p.forward == nullptr || p.backward == nullptr) throw std::runtime_error("irregularity: FFTW plan failed");
  cache.emplace(n, p);
  return p;
}

// Smallest 2^a 3^b 5^c 7^d >= n.
int fft_size(int n) {
  for (int m = std::max(n, 1);; ++m) {
    int r = m;
    for (int f : {2, 3, 5, 7})
      while (r % f == 0) r /= f;
    if (r == 1) return m;
  }
}

// --------------------------------------------------------------------- chirp

// With x_k = x_b + k h and Omega_j = w0 + j' dOmega (w0 = Omega_l + dOmega/2,
// j' = j - 1 = 0..N-1):
//   sum_j c_j exp(i Omega_j x_k) = exp(i w0 k h) sum_j' C_j' theta^(j' k),
//   C_j' = c_j exp(i Omega_j x_b),  theta = exp(i dOmega h).
// Bluestein: j' k = (j'^2 + k^2 - (k - j')^2)/2, so with chi(n) = exp(i alpha n^2),
// alpha = dOmega h / 2,
//   sum_j' C_j' theta^(j'k) = chi(k) sum_j' [C_j' chi(j')] conj(chi(k - j')),
// a linear convolution, evaluated exactly (up to rounding) by a circular one of
// length L >= N + K_b - 1. No frequency has to lie on an FFT grid.
struct Chirp {
  int harmonics = 0, length = 0, block = 0;
  double alpha = 0.0, w0h = 0.0;
  std::vector<cplx> b_hat;   // FFT of conj(chi(m)), m = -(N-1)..K_b-1 (circular), / L
  std::vector<cplx> chi_in;  // chi(j'), j' < N
  std::vector<cplx> post;    // exp(i w0 k h) chi(k), k < K_b
};

// exp(i phase) with the phase reduced mod 2 pi in long double first.
cplx expi(long double phase) {
  const double p = static_cast<double>(std::fmod(phase, kTwoPiL));
  return {std::cos(p), std::sin(p)};
}

std::shared_ptr<const Chirp> make_chirp(int N, int L, int Kb, double alpha, double w0h) {
  auto c = std::make_shared<Chirp>();
  c->harmonics = N;
  c->length = L;
  c->block = Kb;
  c->alpha = alpha;
  c->w0h = w0h;
  const long double a = alpha;
  auto chi = [a](std::int64_t n) {
    const long double n2 = static_cast<long double>(n) * static_cast<long double>(n);
    return expi(a * n2);
  };
  c->chi_in.resize(static_cast<std::size_t>(N));
  for (int j = 0; j < N; ++j) c->chi_in[static_cast<std::size_t>(j)] = chi(j);
  c->post.resize(static_cast<std::size_t>(Kb));
  for (int k = 0; k < Kb; ++k) {
    const long double kk = k;
    c->post[static_cast<std::size_t>(k)] = expi(static_cast<long double>(w0h) * kk + a * kk * kk);
  }
  Buffer b = make_buffer(static_cast<std::size_t>(L));
  for (int i = 0; i < L; ++i) b[static_cast<std::size_t>(i)] = 0.0;
  for (int m = -(N - 1); m < Kb; ++m) {
    const int idx = m >= 0 ? m : m + L;
    b[static_cast<std::size_t>(idx)] = std::conj(chi(m));
  }
  const Plans p = plans_for(L);
  fftw_execute_dft(p.forward, as_fftw(b.get()), as_fftw(b.get()));
  c->b_hat.assign(b.get(), b.get() + L);
  const double inv = 1.0 / L;
  for (auto& v : c->b_hat) v *= inv;
  return c;
}

// Monte Carlo draws thousands of profiles with the same options: keep the last
// few chirps (keyed by every number they depend on, bitwise).
std::shared_ptr<const Chirp> chirp_for(int N, int L, int Kb, double alpha, double w0h) {
  static std::mutex m;
  static std::vector<std::shared_ptr<const Chirp>> cache;
  {
    std::lock_guard lock(m);
    for (const auto& c : cache)
      if (c->harmonics == N && c->length == L && c->block == Kb &&
          std::bit_cast<std::uint64_t>(c->alpha) == std::bit_cast<std::uint64_t>(alpha) &&
          std::bit_cast<std::uint64_t>(c->w0h) == std::bit_cast<std::uint64_t>(w0h))
        return c;
  }
  auto c = make_chirp(N, L, Kb, alpha, w0h);
  std::lock_guard lock(m);
  if (cache.size() >= 8) cache.erase(cache.begin());
  cache.push_back(c);
  return c;
}

}  // namespace

// ----------------------------------------------------------------- public API

double GermanPsd::operator()(double Omega) const {
  const double w2 = Omega * Omega;
  return A_v * Omega_c * Omega_c / ((w2 + Omega_r * Omega_r) * (w2 + Omega_c * Omega_c));
}

Band band(const SynthesisOptions& options) {
  validate(options);
  Band b;
  b.omega_l = 2.0 * std::numbers::pi / options.wavelength_max;
  b.omega_u = 2.0 * std::numbers::pi / options.wavelength_min;
  b.d_omega = (b.omega_u - b.omega_l) / options.harmonics;
  return b;
}

double spectral_variance(const GermanPsd& psd, const SynthesisOptions& options) {
  const Band b = band(options);
  double sum = 0.0;
  for (int j = 1; j <= options.harmonics; ++j) sum += psd(b.omega(j));
  return 2.0 * sum * b.d_omega;
}

Profile Profile::from_psd(const GermanPsd& psd, const random::Stream& phases, double x_begin,
                          double x_end, const SynthesisOptions& options) {
  validate(options);
  std::vector<double> phi(static_cast<std::size_t>(options.harmonics));
  for (std::size_t j = 0; j < phi.size(); ++j)
    phi[j] = 2.0 * std::numbers::pi * phases.uniform_open(j);
  return from_phases(psd, phi, x_begin, x_end, options);
}

Profile Profile::from_phases(const GermanPsd& psd, std::span<const double> phases, double x_begin,
                             double x_end, const SynthesisOptions& options) {
  validate(options);
  require(phases.size() == static_cast<std::size_t>(options.harmonics),
          "from_phases: phases.size() (" + std::to_string(phases.size()) +
              ") must equal options.harmonics (" + std::to_string(options.harmonics) + ")");
  require(std::isfinite(x_begin) && std::isfinite(x_end) && x_end > x_begin,
          "from_psd/from_phases: need finite x_begin < x_end");
  for (double p : phases) require(std::isfinite(p), "from_phases: phases must be finite");

  const Band bd = band(options);
  const int N = options.harmonics;
  const std::int64_t cells = cell_count(x_end - x_begin, options.grid_step);
  const double h = (x_end - x_begin) / static_cast<double>(cells);
  const std::int64_t K = cells + 1;

  // FFT length: up to ~4N the whole grid is one block; beyond, blocks of
  // K_b = L - N + 1 >= 3/4 L points keep the cost ~ (L log L)/K_b per point.
  const std::int64_t target = static_cast<std::int64_t>(std::bit_ceil(static_cast<std::uint64_t>(4 * N)));
  const std::int64_t need = N + K - 1;
  const int L = need <= target ? fft_size(static_cast<int>(need)) : static_cast<int>(target);
  const int Kb = L - N + 1;
  const double alpha = 0.5 * bd.d_omega * h;
  const double w0 = bd.omega_l + 0.5 * bd.d_omega;
  const auto chirp = chirp_for(N, L, Kb, alpha, w0 * h);
  const Plans plans = plans_for(L);

  // Harmonic amplitudes a_j = 2 sqrt(S(Omega_j) dOmega) and r, r', r'' weights.
  std::vector<double> amp(static_cast<std::size_t>(N)), om(static_cast<std::size_t>(N));
  for (int j = 1; j <= N; ++j) {
    om[static_cast<std::size_t>(j - 1)] = bd.omega(j);
    amp[static_cast<std::size_t>(j - 1)] = 2.0 * std::sqrt(psd(bd.omega(j)) * bd.d_omega);
  }

  Profile prof;
  prof.x0_ = x_begin;
  prof.h_ = h;
  prof.nodes_.resize(static_cast<std::size_t>(K));

  Buffer y0 = make_buffer(static_cast<std::size_t>(L));
  Buffer y1 = make_buffer(static_cast<std::size_t>(L));
  Buffer y2 = make_buffer(static_cast<std::size_t>(L));
  const long double omega_lL = bd.omega_l, d_omegaL = bd.d_omega;

  for (std::int64_t k0 = 0; k0 < K; k0 += Kb) {
    const long double xb = static_cast<long double>(x_begin) +
                           static_cast<long double>(k0) * static_cast<long double>(h);
    for (int jp = 0; jp < N; ++jp) {
      const std::size_t j = static_cast<std::size_t>(jp);
      // Omega_j x_b + phi_j in long double (|Omega x| ~ 1e4 rad for km-long tracks).
      const long double Oj = omega_lL + (static_cast<long double>(jp) + 0.5L) * d_omegaL;
      const cplx c = amp[j] * expi(Oj * xb + static_cast<long double>(phases[j])) * chirp->chi_in[j];
      y0[j] = c;
      y1[j] = cplx(0.0, om[j]) * c;        // d/dx: i Omega
      y2[j] = -(om[j] * om[j]) * c;        // d2/dx2: -Omega^2
    }
    for (int i = N; i < L; ++i) {
      const std::size_t u = static_cast<std::size_t>(i);
      y0[u] = y1[u] = y2[u] = 0.0;
    }
    for (cplx* y : {y0.get(), y1.get(), y2.get()}) {
      fftw_execute_dft(plans.forward, as_fftw(y), as_fftw(y));
      for (int i = 0; i < L; ++i) y[i] *= chirp->b_hat[static_cast<std::size_t>(i)];
      fftw_execute_dft(plans.backward, as_fftw(y), as_fftw(y));
    }
    const std::int64_t count = std::min<std::int64_t>(Kb, K - k0);
    for (std::int64_t k = 0; k < count; ++k) {
      const std::size_t u = static_cast<std::size_t>(k);
      const cplx e = chirp->post[u];
      Sample& s = prof.nodes_[static_cast<std::size_t>(k0 + k)];
      s.r = (e * y0[u]).real();
      s.dr = (e * y1[u]).real();
      s.ddr = (e * y2[u]).real();
    }
  }
  apply_taper(prof.nodes_, h, options.taper_length);
  return prof;
}

Profile Profile::from_samples(std::span<const double> x, std::span<const double> r,
                              double taper_length, double grid_step) {
  require(x.size() == r.size(), "from_samples: x and r must have the same size (got " +
                                    std::to_string(x.size()) + " and " + std::to_string(r.size()) + ")");
  require(x.size() >= 2, "from_samples: need at least 2 points");
  require(std::isfinite(grid_step) && grid_step > 0.0, "from_samples: grid_step must be finite and > 0");
  require(std::isfinite(taper_length) && taper_length >= 0.0,
          "from_samples: taper_length must be finite and >= 0");
  for (std::size_t i = 0; i < x.size(); ++i) {
    require(std::isfinite(x[i]) && std::isfinite(r[i]),
            "from_samples: non-finite value at index " + std::to_string(i));
    if (i > 0)
      require(x[i] > x[i - 1], "from_samples: x must be strictly increasing (x[" + std::to_string(i) +
                                   "] <= x[" + std::to_string(i - 1) + "])");
  }

  // Natural cubic spline: second derivatives M_i, M_0 = M_{n-1} = 0, from the
  // tridiagonal system (Thomas algorithm; diagonally dominant, no pivoting).
  const std::size_t n = x.size();
  std::vector<double> M(n, 0.0);
  if (n > 2) {
    const std::size_t m = n - 2;
    std::vector<double> diag(m), upper(m), rhs(m);
    for (std::size_t i = 1; i + 1 < n; ++i) {
      const double hl = x[i] - x[i - 1], hr = x[i + 1] - x[i];
      diag[i - 1] = 2.0 * (hl + hr);
      upper[i - 1] = hr;  // sub-diagonal of row i is hl (= upper of row i-1)
      rhs[i - 1] = 6.0 * ((r[i + 1] - r[i]) / hr - (r[i] - r[i - 1]) / hl);
    }
    for (std::size_t i = 1; i < m; ++i) {
      const double sub = x[i + 1] - x[i];  // h_{i} for row i+1 (one-based i+1)
      const double f = sub / diag[i - 1];
      diag[i] -= f * upper[i - 1];
      rhs[i] -= f * rhs[i - 1];
    }
    M[m] = rhs[m - 1] / diag[m - 1];
    for (std::size_t i = m - 1; i-- > 0;) M[i + 1] = (rhs[i] - upper[i] * M[i + 2]) / diag[i];
  }

  const std::int64_t cells = cell_count(x[n - 1] - x[0], grid_step);
  const double h = (x[n - 1] - x[0]) / static_cast<double>(cells);
  Profile prof;
  prof.x0_ = x[0];
  prof.h_ = h;
  prof.nodes_.resize(static_cast<std::size_t>(cells + 1));
  std::size_t i = 0;  // spline interval [x_i, x_{i+1}]
  for (std::int64_t k = 0; k <= cells; ++k) {
    const double xk = k == cells ? x[n - 1] : x[0] + static_cast<double>(k) * h;
    while (i + 2 < n && xk > x[i + 1]) ++i;
    const double hi = x[i + 1] - x[i];
    const double a = x[i + 1] - xk, b = xk - x[i];
    Sample& s = prof.nodes_[static_cast<std::size_t>(k)];
    s.r = (M[i] * a * a * a + M[i + 1] * b * b * b) / (6.0 * hi) + (r[i] / hi - M[i] * hi / 6.0) * a +
          (r[i + 1] / hi - M[i + 1] * hi / 6.0) * b;
    s.dr = (-M[i] * a * a + M[i + 1] * b * b) / (2.0 * hi) + (r[i + 1] - r[i]) / hi -
           (M[i + 1] - M[i]) * hi / 6.0;
    s.ddr = (M[i] * a + M[i + 1] * b) / hi;
  }
  apply_taper(prof.nodes_, h, taper_length);
  return prof;
}

Sample Profile::at(double x) const { return interpolate(nodes_.data(), nodes_.size(), x0_, h_, x); }

}  // namespace driveby::irregularity
