#pragma once
// Vertical track irregularity r(x) (positive up, metres) with the derivatives
// the wheel kinematics need: a rigid wheel on the rail follows
//   y_w = w(x_w) + r(x_w),   dy_w/dt = ... + v r'(x_w),  d2y_w/dt2 = ... + v^2 r''(x_w).
//
// A profile is synthesised (or read) once onto a fine uniform grid and then
// evaluated by interpolation, so a crossing never sums thousands of cosines
// per wheel per step.
#include "kernels/common/problem.hpp"
#include "kernels/irregularity/sample.hpp"
#include "kernels/random/streams.hpp"

#include <cstddef>
#include <span>
#include <vector>

namespace driveby::irregularity {

/// German track-irregularity PSD, paper Eq. (3), Table 1:
///   S(Omega) = A_v Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2))  [m^2/(rad/m)]
struct GermanPsd {
  double A_v = 4.032e-7;     ///< roughness constant [m^2 rad/m]
  double Omega_c = 0.8246;   ///< cut-off [rad/m]
  double Omega_r = 0.0206;   ///< cut-off [rad/m]

  static GermanPsd low_disturbance() { return {4.032e-7, 0.8246, 0.0206}; }
  static GermanPsd high_disturbance() { return {1.080e-6, 0.8246, 0.0206}; }
  double operator()(double Omega) const;
};

/// Spectral-representation options, paper Eq. (2) and Sec. 2.2.
struct SynthesisOptions {
  int harmonics = 3540;          ///< N
  double wavelength_min = 1.524; ///< L_r,min [m]
  double wavelength_max = 304.8; ///< L_r,max [m]
  double grid_step = 0.02;       ///< interpolation grid [m]
  double taper_length = 10.0;    ///< r is blended from 0 over [x_begin, x_begin + taper] [m]
  bool IsValid(Problem* problem = nullptr) const;
};

class Profile {
 public:
  /// r = 0 everywhere.
  Profile() = default;

  /// Eq. (2) as printed: r(x) = 2 sum_j sqrt(S(Omega_j) dOmega) cos(Omega_j x + phi_j),
  /// Omega_j = Omega_l + (j - 1/2) dOmega, phases uniform in [0, 2 pi) drawn from
  /// `phases` (word j of the stream gives phi_j), on the grid covering [x_begin, x_end].
  static Profile from_psd(const GermanPsd& psd, const random::Stream& phases, double x_begin,
                          double x_end, const SynthesisOptions& options = {});

  /// Same, with explicit phases (size = options.harmonics).
  static Profile from_phases(const GermanPsd& psd, std::span<const double> phases, double x_begin,
                             double x_end, const SynthesisOptions& options = {});

  /// A measured profile given at strictly increasing x (e.g. from CSV), tapered
  /// like the synthetic one; it is resampled onto the uniform grid.
  static Profile from_samples(std::span<const double> x, std::span<const double> r,
                              double taper_length, double grid_step = 0.02);

  /// r, r', r'' at x. Outside the grid the profile continues flat at its end value.
  Sample at(double x) const;

  bool is_flat() const { return nodes_.empty(); }
  double x_begin() const { return x0_; }
  double x_end() const { return x0_ + h_ * (nodes_.empty() ? 0.0 : double(nodes_.size() - 1)); }

  /// Spacing of the interpolation grid actually used [m]. It is the requested
  /// grid_step shrunk (by less than one part in the number of cells) so that
  /// the grid ends exactly at x_end; 1 for a flat profile.
  double grid_step() const { return h_; }
  /// Number of grid nodes (0 for a flat profile).
  std::size_t grid_size() const { return nodes_.size(); }
  /// Tapered r, r', r'' at grid node i (x = x_begin() + i grid_step()), exactly
  /// as synthesised / resampled, before any interpolation.
  const Sample& node(std::size_t i) const { return nodes_[i]; }

 private:
  double x0_ = 0.0;
  double h_ = 1.0;
  // Grid values of r, r', r'' (already tapered), interleaved so that one cell's
  // two nodes are six adjacent doubles; at() interpolates between them.
  std::vector<Sample> nodes_;
};

/// Spatial frequencies of Eq. (2) for `options`: Omega_l = 2 pi / L_max,
/// Omega_u = 2 pi / L_min, dOmega = (Omega_u - Omega_l) / N [rad/m]. The paper
/// prints dOmega = (Omega_c - Omega_r)/N, a typo for the band limits (see docs).
struct Band {
  double omega_l = 0.0;
  double omega_u = 0.0;
  double d_omega = 0.0;
  /// Omega_j = Omega_l + (j - 1/2) dOmega, j = 1..N (one-based as in the paper).
  double omega(int j) const { return omega_l + (j - 0.5) * d_omega; }
};
Band band(const SynthesisOptions& options);

/// Exact variance of Eq. (2) over the harmonics: 2 sum_j S(Omega_j) dOmega.
double spectral_variance(const GermanPsd& psd, const SynthesisOptions& options = {});

}  // namespace driveby::irregularity
