#pragma once
// A profile's value at one position and its interpolation between grid
// nodes, in a header of its own with no dependencies: the same arithmetic
// serves Profile::at and the CUDA lane step (kernels/vtbi/lane_step.hpp),
// which reads the nodes from device memory.
#include "kernels/common/host_device.hpp"

#include <cstddef>
#include <limits>

namespace driveby::irregularity {

struct Sample {
  double r = 0.0;    ///< [m]
  double dr = 0.0;   ///< dr/dx [-]
  double ddr = 0.0;  ///< d2r/dx2 [1/m]
};

/// r, r', r'' at t in [0, 1] of the grid cell of length h from node p
/// (pr, pdr, pddr) to node q: the cubic Hermite of interpolate(), for any
/// number type (double, or a pack of lanes: the SIMD lane kernel
/// interpolates every lane's wheel at once, kernels/vtbi/fast_solver_lanes.cpp).
/// Always inlined: the lane kernels are compiled once per instruction set
/// and must not share an out-of-line copy (kernels/simd/lanes.hpp).
template <class T>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline void hermite(const T& t, const T& h, const T& pr, const T& pdr,
                                                              const T& pddr, const T& qr, const T& qdr,
                                                              const T& qddr, T& r, T& dr, T& ddr) {
  // Cubic Hermite basis on [0, 1] and its t-derivative.
  //   r   = Hermite(r, slopes r')        C1, error <= h^4/384 max|r^(4)|
  //   r'  = Hermite(r', slopes r'')      C1, error <= h^4/384 max|r^(5)|
  //   r'' = d/dx of the r' interpolant   C0 (= nodal r'' at the nodes),
  //                                      error <= sqrt(3)/216 h^3 max|r^(5)|
  const T s = 1.0 - t;
  const T h00 = (1.0 + 2.0 * t) * s * s, h10 = t * s * s;
  const T h01 = t * t * (3.0 - 2.0 * t), h11 = -t * t * s;
  const T d00 = -6.0 * t * s, d10 = s * (1.0 - 3.0 * t);
  const T d01 = 6.0 * t * s, d11 = t * (3.0 * t - 2.0);
  r = h00 * pr + h10 * h * pdr + h01 * qr + h11 * h * qdr;
  dr = h00 * pdr + h10 * h * pddr + h01 * qdr + h11 * h * qddr;
  ddr = (d00 * pdr + d01 * qdr) / h + d10 * pddr + d11 * qddr;
}

/// r, r', r'' at x of the profile whose `count` grid nodes lie at
/// x0 + i h. Outside the grid the profile continues flat at its end value;
/// no nodes is the flat profile r = 0.
DRIVEBY_HOST_DEVICE inline Sample interpolate(const Sample* nodes, std::size_t count, double x0, double h, double x) {
  if (count == 0) return {};
  const double u = (x - x0) / h;
  const std::size_t last = count - 1;
  if (!(u >= 0.0)) {
    if (u != u) {
      const double q = std::numeric_limits<double>::quiet_NaN();
      return {q, q, q};
    }
    return {nodes[0].r, 0.0, 0.0};
  }
  if (u > static_cast<double>(last)) return {nodes[last].r, 0.0, 0.0};
  const std::size_t cell = static_cast<std::size_t>(u);
  const std::size_t i = cell < last - 1 ? cell : last - 1;
  const double t = u - static_cast<double>(i);
  const Sample& p = nodes[i];
  const Sample& q = nodes[i + 1];
  Sample out;
  hermite(t, h, p.r, p.dr, p.ddr, q.r, q.dr, q.ddr, out.r, out.dr, out.ddr);
  return out;
}

}  // namespace driveby::irregularity
