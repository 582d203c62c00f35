#pragma once
// Segmentation of a record into frames (paper Sec. 2.3.1 and 3.2 item 4).
//
// Samples are 0-based; sample i lies at time t_first + i / fs. Frame j
// (j = 0 .. count-1) covers samples first_sample(j) .. first_sample(j) +
// window - 1, where first_sample(j) = start + j * hop for an explicit
// framing. Its centre time is t_first + (first_sample(j) + (window-1)/2)/fs.
//
// Bridge alignment (the paper's default): frame j is centred on the time the
// instrumented car-body centre passes x_j = j L / (F - 1); at constant speed
// that is t0 + j (t1 - t0)/(F - 1), with t0/t1 the times the body centre
// passes the bridge start/end. The hop is (t1 - t0)/(F - 1) seconds and the
// window round(hop_samples * 64/30) samples, so consecutive windows overlap
// by 34/64 of their length. Because hop_samples is rarely an integer, each
// aligned frame starts at its own nearest sample (`starts`), so the centres
// never drift by more than half a sample from the nominal times.
#include <cstddef>
#include <string>
#include <vector>

namespace driveby::signal {

/// Window / hop ratio of the paper: overlap 34/64 of the window.
inline constexpr double kPaperWindowOverHop = 64.0 / 30.0;

struct Framing {
  std::size_t start = 0;   ///< first sample of frame 0
  std::size_t window = 0;  ///< samples per frame (>= 2 for an MFCC)
  std::size_t hop = 0;     ///< samples between successive frame starts
  std::size_t count = 0;   ///< number of frames
  /// Optional per-frame first samples (bridge-aligned framings). When not
  /// empty it has `count` entries and replaces start + j * hop; `start` and
  /// `hop` then hold starts[0] and the rounded mean hop, for information.
  std::vector<std::size_t> starts;

  std::size_t first_sample(std::size_t j) const { return starts.empty() ? start + j * hop : starts[j]; }
  /// One past the last sample any frame touches (0 for count == 0).
  std::size_t end_sample() const { return count == 0 ? 0 : first_sample(count - 1) + window; }
  /// Centre time of frame j, s.
  double center_time(std::size_t j, double fs, double t_first = 0.0) const {
    return t_first + (static_cast<double>(first_sample(j)) + 0.5 * static_cast<double>(window - 1)) / fs;
  }
};

/// Throws std::invalid_argument (message names frame, samples and record
/// length) unless window >= 1, count >= 1, starts is empty or has count
/// entries, and every frame lies inside a record of n_samples samples.
void check_framing(const Framing& framing, std::size_t n_samples);

/// Explicit framing {start, window, hop, count}; validated against n_samples.
Framing explicit_framing(std::size_t start, std::size_t window, std::size_t hop, std::size_t count,
                         std::size_t n_samples);

/// The CLI default when the bridge position is unknown: `frames` frames with
/// window / hop = window_over_hop spread evenly over samples [first, first+n):
/// hop = floor(n / (frames - 1 + window_over_hop)), window =
/// round(hop * window_over_hop) (reduced by one if rounding overshoots), and
/// the unused remainder split equally before the first and after the last
/// frame. frames == 1 gives one window of all n samples.
/// Throws std::invalid_argument if the hop would be < 1 or window < 2.
Framing covering_framing(std::size_t n_samples, std::size_t frames = 22,
                         double window_over_hop = kPaperWindowOverHop, std::size_t first = 0);

struct BridgeFramingOptions {
  std::size_t frames = 22;                         ///< F, frames along the span (>= 2)
  double window_over_hop = kPaperWindowOverHop;    ///< window / hop (paper 64/30)
  /// > 0: every frame is this many samples long, whatever the speed (the
  /// centres stay on x_j); 0: the paper's round(hop_samples x window_over_hop),
  /// a whole number of samples that steps with the speed (about 224..234 samples
  /// over 144 +- 3 km/h at fs = 2 kHz, dt = 0.5 ms), so features jump between speeds.
  std::size_t window = 0;
};

struct BridgeFraming {
  Framing framing;
  std::vector<double> t_center;  ///< realised centre time of each frame, s (within 0.5/fs of nominal)
  std::vector<double> t_nominal; ///< t0 + j (t1 - t0)/(F - 1), s
  std::vector<double> position;  ///< x_j = j L / (F - 1), m from the bridge start
};

/// Bridge-aligned framing of a record of n_samples samples at fs, sample 0 at
/// time t_first. t0 / t1: times the instrumented car-body centre passes the
/// bridge start / end (t1 > t0, constant speed); span_length: L in m.
/// Throws std::invalid_argument if an input is out of range or a frame runs
/// outside the record (the message says which frame and by how much).
BridgeFraming bridge_aligned_framing(double fs, double t0, double t1, double span_length,
                                     std::size_t n_samples, const BridgeFramingOptions& options = {},
                                     double t_first = 0.0);

}  // namespace driveby::signal
