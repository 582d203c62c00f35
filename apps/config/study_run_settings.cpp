// What a run takes from a loaded study beyond the study itself: the device
// and lanes (study_device), the output (resolve_output) and the study's hash
// text (fnv1a_hex), declared in study_config.hpp.
#include "apps/config/study_config.hpp"

#include "apps/common/input_error.hpp"
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/engine.hpp"

#include <algorithm>
#include <cstdio>

namespace driveby::app {

namespace mc = driveby::montecarlo;

std::string fnv1a_hex(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

StudyDevice study_device(const StudyConfig& c, const std::string& device_option, std::size_t lanes_option) {
  const std::string file = c.source.string();
  StudyDevice d;
  d.device = device_option.empty() ? c.device : (device_option == "cuda" ? vtbi::Device::cuda : vtbi::Device::cpu);
  const std::string key = device_option.empty() ? file + ": study.device = \"cuda\"" : "--device cuda";
  d.lanes = lanes_option > 0 ? lanes_option
                             : (c.lanes > 0 ? c.lanes
                                            : (d.device == vtbi::Device::cuda ? vtbi::cuda::kDefaultLanes
                                                                              : vtbi::FastCrossingBatch::default_lanes()));
  if (d.device == vtbi::Device::cpu) {
    if (d.lanes > static_cast<std::size_t>(kMaxCpuLanes))
      throw InputError((lanes_option > 0 ? std::string("--lanes") : file + ": study.lanes") + ": " +
                       std::to_string(d.lanes) + " crossings per batch: at most " + std::to_string(kMaxCpuLanes) +
                       " on the CPU (up to " + std::to_string(vtbi::cuda::kMaxLanes) + " with device cuda)");
    d.name = "cpu";
    return d;
  }
  std::string why;
  if (!vtbi::cuda::available(&why)) throw InputError(key + ": " + why + "; use device cpu (nothing was written)");
  // The nominal system at the fastest grid speed (the most steps) and its
  // track profile's grid: what one lane of a batch holds.
  vtbi::ModelParams m = c.study.model;
  m.vehicle.speed = *std::max_element(c.study.speeds_kmh.begin(), c.study.speeds_kmh.end()) / 3.6;
  const vtbi::System nominal(m);
  const auto nodes = static_cast<std::size_t>(mc::profile_end(c.study) / irregularity::SynthesisOptions{}.grid_step) + 2;
  if (!vtbi::cuda::fits(nominal, d.lanes, nodes, &why))
    throw InputError(key + ": " + why + ": lower " + (lanes_option > 0 ? std::string("--lanes") : "study.lanes") +
                     " (nothing was written)");
  d.name = vtbi::cuda::device_name();
  return d;
}

mc::SamplesOutput resolve_output(const StudyConfig& cfg, const std::string& format) {
  mc::SamplesOutput o = cfg.output;
  if (const auto named = mc::samples_format_named(format)) o.format = *named;
  else if (!format.empty()) throw InputError("--format: '" + format + "' is not a format (allowed: csv, hdf5)");
  if (o.features && o.format != mc::SamplesFormat::hdf5)
    throw InputError(cfg.source.string() + ": key 'output.features'" +
                     (cfg.output_features_line ? " (line " + std::to_string(cfg.output_features_line) + ")" : "") +
                     ": true needs output.format = \"hdf5\" (the features go to samples.h5), this run writes csv" +
                     (format == "csv" ? " (--format csv)" : "") + "; allowed: true with \"hdf5\", or false");
  o.study_hash = cfg.hash;
  o.version = DRIVEBY_VERSION;
  return o;
}

}  // namespace driveby::app
