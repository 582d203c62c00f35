#pragma once
// The study file (TOML) of `driveby study`, documented key by key in
// docs/studies.md: [study], [grid], [variability], [features] and the
// nominal model [vehicle], [track], [bridge] (apps/config/model_config.hpp).
// Reading type-checks every key, refuses unknown ones, records the resolved
// study (defaults filled in) and runs the model checks, so that a bad file
// fails before anything is written.
#include "kernels/cuda/crossing_batch.hpp"
#include "montecarlo/results.hpp"
#include "montecarlo/study.hpp"

#include <nlohmann/json.hpp>
#include <toml.hpp>

#include <cstddef>
#include <filesystem>
#include <string>

namespace driveby::app {

/// Lanes per batch on the CPU: the SIMD kernels gain nothing past a few packs.
inline constexpr long kMaxCpuLanes = 64;

struct StudyConfig {
  std::filesystem::path source;
  montecarlo::Study study;
  std::size_t lanes = 0;     ///< [study] lanes (0 = SIMD width, or cuda::kDefaultLanes on the GPU)
  vtbi::Device device = vtbi::Device::cpu;  ///< [study] device
  nlohmann::json resolved;   ///< every key with its value
  std::string hash;          ///< of the resolved study without study.lanes and study.device (neither changes results)
  /// [output]: how the samples are written. Not part of the study: neither in
  /// `resolved` nor in the hash (a study resumes whatever it is written as).
  montecarlo::SamplesOutput output;
  nlohmann::json output_resolved;
  std::size_t output_features_line = 0;  ///< line of output.features (0: not set)
};

/// Reads and checks a study file; throws InputError naming the file and key.
StudyConfig load_study_config(const std::filesystem::path& path);

/// The same for a document already parsed (Python's dict configs); `name`
/// stands for the file in messages (e.g. "<dict>").
StudyConfig load_study_config(const toml::value& document, const std::filesystem::path& name);

/// The output of a run: cfg.output with `format` ("csv", "hdf5"; empty = the
/// file's [output] format) in its place, study_hash and version filled in.
/// Throws InputError naming the file and output.features when features are
/// asked for without HDF5.
montecarlo::SamplesOutput resolve_output(const StudyConfig& cfg, const std::string& format);

/// Where a study run integrates its crossings, how many per batch, and the
/// name runs[] records ("cpu", or the GPU's).
struct StudyDevice {
  vtbi::Device device = vtbi::Device::cpu;
  std::size_t lanes = 0;
  std::string name;
};

/// --device (when not empty) over [study] device, --lanes (when not 0) over
/// [study] lanes over the device's default. Throws InputError naming the key
/// when the device is cuda and this build has no CUDA backend, no GPU is
/// present or the batch would not fit its memory, or when more than 64
/// lanes are asked of the CPU.
StudyDevice study_device(const StudyConfig& config, const std::string& device_option, std::size_t lanes_option);

/// 16 hex digits of FNV-1a 64 over `text`.
std::string fnv1a_hex(const std::string& text);

}  // namespace driveby::app
