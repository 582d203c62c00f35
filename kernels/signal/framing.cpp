#include "kernels/signal/framing.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace driveby::signal {

namespace {
[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }
}  // namespace

void check_framing(const Framing& f, std::size_t n_samples) {
  if (f.window < 1) fail("framing: window must be at least 1 sample");
  if (f.count < 1) fail("framing: at least one frame is needed");
  if (!f.starts.empty() && f.starts.size() != f.count)
    fail("framing: " + std::to_string(f.starts.size()) + " frame starts given for " +
         std::to_string(f.count) + " frames");
  for (std::size_t j = 0; j < f.count; ++j) {
    const std::size_t a = f.first_sample(j);
    if (a + f.window > n_samples) {
      std::ostringstream m;
      m << "framing: frame " << j << " covers samples " << a << ".." << a + f.window - 1
        << " but the record has " << n_samples << " samples (0.." << (n_samples == 0 ? 0 : n_samples - 1)
        << ")";
      if (j == 0) m << "; the record is shorter than one window of " << f.window << " samples";
      fail(m.str());
    }
  }
}

Framing explicit_framing(std::size_t start, std::size_t window, std::size_t hop, std::size_t count,
                         std::size_t n_samples) {
  Framing f{start, window, hop, count, {}};
  if (count > 1 && hop < 1) fail("framing: hop must be at least 1 sample");
  check_framing(f, n_samples);
  return f;
}

Framing covering_framing(std::size_t n, std::size_t frames, double ratio, std::size_t first) {
  if (frames < 1) fail("framing: at least one frame is needed");
  if (!(ratio > 0.0) || !std::isfinite(ratio)) fail("framing: window/hop ratio must be positive");
  Framing f;
  f.count = frames;
  if (frames == 1) {
    f.window = n;
    f.hop = n;
  } else {
    const double h = std::floor(static_cast<double>(n) / (static_cast<double>(frames - 1) + ratio));
    if (h < 1.0)
      fail("framing: " + std::to_string(n) + " samples are too few for " + std::to_string(frames) +
           " frames");
    f.hop = static_cast<std::size_t>(h);
    f.window = static_cast<std::size_t>(std::llround(h * ratio));
    while (f.window > 0 && (frames - 1) * f.hop + f.window > n) --f.window;
  }
  if (f.window < 2)
    fail("framing: " + std::to_string(n) + " samples give a window of fewer than 2 samples for " +
         std::to_string(frames) + " frames");
  f.start = first + (n - ((frames - 1) * f.hop + f.window)) / 2;
  check_framing(f, first + n);
  return f;
}

BridgeFraming bridge_aligned_framing(double fs, double t0, double t1, double L, std::size_t n_samples,
                                     const BridgeFramingOptions& o, double t_first) {
  if (!(fs > 0.0) || !std::isfinite(fs)) fail("bridge framing: fs must be positive and finite");
  if (!std::isfinite(t0) || !std::isfinite(t1) || !(t1 > t0))
    fail("bridge framing: the bridge exit time t1 must be later than the entry time t0");
  if (!(L > 0.0) || !std::isfinite(L)) fail("bridge framing: span length must be positive");
  if (o.frames < 2) fail("bridge framing: at least 2 frames are needed (F >= 2)");
  if (!(o.window_over_hop > 0.0) || !std::isfinite(o.window_over_hop))
    fail("bridge framing: window/hop ratio must be positive");
  const std::size_t F = o.frames;
  const double hop_s = (t1 - t0) / static_cast<double>(F - 1);
  const double hop_samples = hop_s * fs;
  const auto window =
      o.window > 0 ? o.window : static_cast<std::size_t>(std::llround(hop_samples * o.window_over_hop));
  if (window < 2)
    fail("bridge framing: the window would be " + std::to_string(window) +
         " samples; raise fs or lower the number of frames");
  BridgeFraming out;
  out.framing.window = window;
  out.framing.count = F;
  out.framing.hop = static_cast<std::size_t>(std::max<long long>(1, std::llround(hop_samples)));
  out.framing.starts.resize(F);
  out.t_center.resize(F);
  out.t_nominal.resize(F);
  out.position.resize(F);
  const double half = 0.5 * static_cast<double>(window - 1);
  for (std::size_t j = 0; j < F; ++j) {
    const double tc = t0 + static_cast<double>(j) * hop_s;
    const double first = std::round((tc - t_first) * fs - half);
    const double last = first + static_cast<double>(window) - 1.0;
    if (first < 0.0 || last > static_cast<double>(n_samples) - 1.0) {
      std::ostringstream m;
      m << "bridge framing: frame " << j << " (centre t = " << tc << " s, window " << window
        << " samples) would cover samples " << static_cast<long long>(first) << ".."
        << static_cast<long long>(last) << " but the record has " << n_samples
        << " samples; lengthen the approach/exit or shorten the window";
      fail(m.str());
    }
    out.framing.starts[j] = static_cast<std::size_t>(first);
    out.t_nominal[j] = tc;
    out.t_center[j] = out.framing.center_time(j, fs, t_first);
    out.position[j] = static_cast<double>(j) * L / static_cast<double>(F - 1);
  }
  out.framing.start = out.framing.starts[0];
  return out;
}

}  // namespace driveby::signal
