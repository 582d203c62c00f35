#pragma once
// The per-wheel physics written once for any number type: double (the
// reference solver, System::moving_terms) or an xsimd pack of lanes (the fast
// solver's lane kernels, which evaluate every lane's wheels at once). No
// Eigen here, and everything always inlined: the lane kernels are compiled
// per instruction set and must not share an out-of-line copy
// (kernels/simd/lanes.hpp). Callable from CUDA device code too
// (kernels/vtbi/lane_step.hpp).
#include "kernels/common/host_device.hpp"

namespace driveby::vtbi {

/// Cubic Hermite N, dN/dx and d2N/dx2 at xi = (x - x1) / l of an element of
/// length l (DOFs [w1, theta1, w2, theta2], beam_element.hpp).
template <class T>
struct HermiteShapeOf {
  T N[4], dN[4], ddN[4];
};

template <class T>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline HermiteShapeOf<T> hermite_shape(const T& xi, double l) {
  HermiteShapeOf<T> s;
  const T x2 = xi * xi, x3 = x2 * xi;
  s.N[0] = 1.0 - 3.0 * x2 + 2.0 * x3;
  s.N[1] = l * (xi - 2.0 * x2 + x3);
  s.N[2] = 3.0 * x2 - 2.0 * x3;
  s.N[3] = l * (x3 - x2);
  s.dN[0] = (6.0 * x2 - 6.0 * xi) / l;
  s.dN[1] = 1.0 - 4.0 * xi + 3.0 * x2;
  s.dN[2] = (6.0 * xi - 6.0 * x2) / l;
  s.dN[3] = 3.0 * x2 - 2.0 * xi;
  s.ddN[0] = (12.0 * xi - 6.0) / (l * l);
  s.ddN[1] = (6.0 * xi - 4.0) / l;
  s.ddN[2] = (6.0 - 12.0 * xi) / (l * l);
  s.ddN[3] = (6.0 * xi - 2.0) / l;
  return s;
}

/// The physics of the moving terms (system.hpp) for one wheel of mass m, suspension k, c
/// (to the vehicle), extra load f_ext, speed v, at shape s with irregularity
/// r, r', r'', for any number type (double, or an xsimd pack of lanes). With
/// the shape zeroed (a wheel off the beam) only f_vehicle survives.
template <class T>
struct WheelTermsOf {
  T m_row[4], c_row[4], k_row[4], cv_row[4], kv_row[4];
  T c_att, k_att, f_beam, f_vehicle;
};

template <class T>
[[gnu::always_inline]] DRIVEBY_HOST_DEVICE inline WheelTermsOf<T> wheel_terms(const T& m, const T& k, const T& c, const T& f_ext,
                                                          const T& v, const T& g, const HermiteShapeOf<T>& s,
                                                          const T& r, const T& dr, const T& ddr) {
  WheelTermsOf<T> t;
  // The suspension force from the irregularity acts on the vehicle wherever the wheel is.
  const T f_irr = k * r + c * v * dr;
  t.f_vehicle = f_irr;
  const T mv2 = m * v * v, cv = c * v, m2v = 2.0 * m * v;
  for (int b = 0; b < 4; ++b) {
    t.m_row[b] = m * s.N[b];
    t.c_row[b] = m2v * s.dN[b] + c * s.N[b];
    t.k_row[b] = mv2 * s.ddN[b] + k * s.N[b] + cv * s.dN[b];
    t.cv_row[b] = -c * s.N[b];
    t.kv_row[b] = -k * s.N[b] - cv * s.dN[b];
  }
  t.c_att = -c;
  t.k_att = -k;
  t.f_beam = -(m * g + f_ext + mv2 * ddr + f_irr);
  return t;
}

}  // namespace driveby::vtbi
