#pragma once
// Counter-based random streams (Random123 Philox4x64-10).
//
// Every random draw in driveby is a pure function of
//   (study seed, stream purpose) -> Philox key
//   (scenario, sample, substream and crossing, block) -> Philox counter
// so a draw never depends on how many draws came before it, on the thread
// that makes it, on the SIMD lane it rides in, or on the order of execution
// (the OpenMC idea of one reproducible stream per history). One Philox call
// yields four 64-bit words; `block` numbers successive groups of four.
#include <Random123/philox.h>
#include <Random123/uniform.hpp>

#include <cmath>
#include <cstdint>
#include <numbers>

namespace driveby::random {

/// What a stream is used for; part of the key, so streams never overlap.
enum class Purpose : std::uint64_t {
  irregularity_phase = 1,  ///< phases of the track-irregularity harmonics
  measurement_noise = 2,   ///< additive noise on recorded channels
  operating_condition = 3, ///< speed jitter, payload, temperature, ...
  damage_state = 4,        ///< damage drawn per sample: (scenario, sample, 0) count, (scenario, sample, 1 + region) position, length, severity
  bootstrap = 5,           ///< resampling in the statistics layer
  training = 6,            ///< healthy training crossings of the novelty scores
};

/// Identifies one independent stream of uniforms/normals.
struct StreamId {
  std::uint64_t seed = 0;
  Purpose purpose = Purpose::irregularity_phase;
  std::uint64_t scenario = 0;
  std::uint64_t sample = 0;
  /// Free sub-stream index (e.g. 0 = reference crossing, 1 = test crossing).
  std::uint32_t substream = 0;
  /// Crossing of a sample (several crossings per assessment); shares counter
  /// word 2 with the substream, in its low 32 bits, so crossing 0 gives the
  /// numbers of a stream without one.
  std::uint32_t crossing = 0;
};

/// Random access to the stream: word(i) is the i-th 64-bit word.
class Stream {
 public:
  explicit Stream(const StreamId& id) : id_(id) {
    key_ = {{id.seed, static_cast<std::uint64_t>(id.purpose)}};
  }

  /// Four 64-bit words of block `block`.
  r123::Philox4x64::ctr_type block(std::uint64_t block) const {
    const std::uint64_t hi = (static_cast<std::uint64_t>(id_.substream) << 32) | id_.crossing;
    r123::Philox4x64::ctr_type ctr = {{id_.scenario, id_.sample, hi, block}};
    return r123::Philox4x64{}(ctr, key_);
  }

  /// Uniform on the open interval (0, 1): safe for log() and Box-Muller.
  double uniform_open(std::uint64_t index) const {
    const auto b = block(index / 4);
    return r123::u01fixedpt<double>(b.v[index % 4]);
  }

  /// Standard normal number `index` (Box-Muller on words 2*index/2*index+1;
  /// both halves of a pair are used, so normal(2k) and normal(2k+1) share a block).
  double normal(std::uint64_t index) const {
    const auto b = block(index / 2);
    const unsigned pair = static_cast<unsigned>(index % 2) * 2;
    const double u1 = r123::u01fixedpt<double>(b.v[pair]);
    const double u2 = r123::u01fixedpt<double>(b.v[pair + 1]);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

  const StreamId& id() const { return id_; }

 private:
  StreamId id_;
  r123::Philox4x64::key_type key_;
};

}  // namespace driveby::random
