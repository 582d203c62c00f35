#include "kernels/signal/dct.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace driveby::signal {

CepstralTransform::CepstralTransform(std::size_t m, DctType type, bool drop_zero)
    : m_(m), rows_(drop_zero && type == DctType::paper ? m - 1 : m), type_(type) {
  if (m < 1) throw std::invalid_argument("cepstral transform: need at least one filter");
  if (rows_ < 1) throw std::invalid_argument("cepstral transform: dropping the zero coefficient leaves none");
  c_.resize(rows_ * m);
  const double M = static_cast<double>(m);
  for (std::size_t r = 0; r < rows_; ++r) {
    const double k = static_cast<double>(r + (type == DctType::paper ? 1 : 0));
    const double s = type == DctType::paper ? 1.0 : (r == 0 ? std::sqrt(1.0 / M) : std::sqrt(2.0 / M));
    for (std::size_t i = 0; i < m; ++i) {
      // Paper: n = i + 2, so (n - 3/2) = i + 1/2.
      c_[r * m + i] = s * std::cos(std::numbers::pi / M * (static_cast<double>(i) + 0.5) * k);
    }
  }
}

void CepstralTransform::apply(const double* in, double* out) const {
  for (std::size_t r = 0; r < rows_; ++r) {
    const double* row = c_.data() + r * m_;
    double acc = 0.0;
    for (std::size_t i = 0; i < m_; ++i) acc += row[i] * in[i];
    out[r] = acc;
  }
}

}  // namespace driveby::signal
