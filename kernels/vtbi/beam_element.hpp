#pragma once
// Euler-Bernoulli beam element with cubic Hermite interpolation.
//
// Element DOFs [w1, theta1, w2, theta2] (theta = dw/dx), length l, local
// coordinate xi = (x - x1) / l in [0, 1]. The same shape functions serve the
// element matrices, the wheel-contact coupling (a wheel at x sees
// w(x) = N(x)^T u_e) and the probes that read the beam between nodes.
#include "kernels/vtbi/wheel_physics.hpp"

#include <Eigen/Core>

namespace driveby::vtbi {

using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat4 = Eigen::Matrix<double, 4, 4>;

/// The same as Eigen vectors.
struct HermiteShape {
  Vec4 N, dN, ddN;

  static HermiteShape at(double xi, double l) {
    const HermiteShapeOf<double> h = hermite_shape(xi, l);
    HermiteShape s;
    for (int b = 0; b < 4; ++b) {
      s.N(b) = h.N[b];
      s.dN(b) = h.dN[b];
      s.ddN(b) = h.ddN[b];
    }
    return s;
  }
};

/// Bending stiffness matrix EI/l^3 [...].
inline Mat4 beam_stiffness(double EI, double l) {
  Mat4 k;
  const double l2 = l * l;
  k << 12, 6 * l, -12, 6 * l,
       6 * l, 4 * l2, -6 * l, 2 * l2,
       -12, -6 * l, 12, -6 * l,
       6 * l, 2 * l2, -6 * l, 4 * l2;
  return k * (EI / (l2 * l));
}

/// Consistent mass matrix m l / 420 [...] (m = mass per unit length).
inline Mat4 beam_consistent_mass(double m, double l) {
  Mat4 M;
  const double l2 = l * l;
  M << 156, 22 * l, 54, -13 * l,
       22 * l, 4 * l2, 13 * l, -3 * l2,
       54, 13 * l, 156, -22 * l,
       -13 * l, -3 * l2, -22 * l, 4 * l2;
  return M * (m * l / 420.0);
}

}  // namespace driveby::vtbi
