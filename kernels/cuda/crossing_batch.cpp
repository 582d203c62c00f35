#include "kernels/cuda/crossing_batch.hpp"

#include "kernels/vtbi/fast_solver_lanes.hpp"
#include "kernels/vtbi/portable_batch.hpp"

#if DRIVEBY_CUDA
#include "kernels/cuda/device.hpp"
#endif

#include <algorithm>
#include <chrono>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <utility>

namespace driveby::vtbi {

std::string_view device_name(Device d) { return d == Device::cuda ? "cuda" : "cpu"; }

std::optional<Device> parse_device(std::string_view name) {
  if (name == "cpu") return Device::cpu;
  if (name == "cuda") return Device::cuda;
  return std::nullopt;
}

namespace cuda {

namespace {

constexpr const char* kNoBackend =
    "this build has no CUDA backend (configure with nvcc on PATH and -DDRIVEBY_CUDA=ON)";
/// The recorded entries of a block of steps take at most this much memory
/// (device and host alike); a block is at most 256 steps.
constexpr std::size_t kRecordBytes = std::size_t{256} << 20;
constexpr long kMaxBlockSteps = 256;

/// Distinct constrained-free DOFs of the contact beam and the bridge: the
/// rows of the precomputed inverse block (FastCrossingBatch).
std::size_t coupled_dofs(const System& s) {
  std::vector<int> dofs;
  for (const BeamMesh* beam : {&s.contact_beam(), &s.bridge_mesh()})
    for (std::size_t i = 0; i < beam->w_dof.size(); ++i)
      for (int d : {beam->w_dof[i], beam->theta_dof[i]})
        if (d >= 0) dofs.push_back(d);
  std::sort(dofs.begin(), dofs.end());
  return static_cast<std::size_t>(std::unique(dofs.begin(), dofs.end()) - dofs.begin());
}

}  // namespace

std::size_t bytes_needed(const System& s, std::size_t lanes, std::size_t profile_nodes) {
  const std::size_t ns1 = static_cast<std::size_t>(s.structure_size()) + 1, nv = static_cast<std::size_t>(s.vehicle_size());
  const std::size_t W = s.wheels().size();
  std::size_t damaged = 0;
  for (int e = 0; e < s.bridge_mesh().elements; ++e) damaged += s.bridge_element_factor(e) != 1.0;
  const std::size_t R = W + 2 * damaged, nc = coupled_dofs(s);
  const step::Layout at(static_cast<int>(W), static_cast<int>(R), static_cast<int>(nv));
  const std::size_t per_lane = 8 * (3 * ns1 + 5 * ns1 + 3 * nv + static_cast<std::size_t>(at.doubles) + 6 * W +
                                    nv * W + W * W + 9 * (R - W) + 3 * nv * nv + nv + 2 + 3 * profile_nodes) +
                               4 * static_cast<std::size_t>(at.indices) + 4 * 4;
  const std::size_t constant = 8 * nc * nc + 8 * 40 * ns1;  // inverse block; factor, K and C, indices
  return constant + lanes * per_lane + kRecordBytes;
}

#if !DRIVEBY_CUDA

bool available(std::string* why) {
  if (why) *why = kNoBackend;
  return false;
}
std::string device_name() { return {}; }
bool fits(const System&, std::size_t, std::size_t, std::string* why) { return available(why); }

struct CrossingBatch::Resident {};
CrossingBatch::CrossingBatch(const FastCrossingBatch& batch) : batch_(batch) {}
CrossingBatch::~CrossingBatch() = default;
double CrossingBatch::loop_seconds() const { return 0.0; }
CrossingBatch::LoopTimes CrossingBatch::loop_times() const { return {}; }
std::vector<CrossingResult> CrossingBatch::run(std::span<const System* const>,
                                               std::span<const irregularity::Profile* const>,
                                               const CrossingOptions&) const {
  throw std::runtime_error(kNoBackend);
}

#else

bool available(std::string* why) {
  std::string reason;
  if (device::count(&reason) > 0) return true;
  if (why) *why = reason;
  return false;
}

std::string device_name() { return available() ? device::name() : std::string(); }

namespace {
std::size_t mib(std::size_t bytes) { return (bytes + (std::size_t{1} << 20) - 1) >> 20; }
}  // namespace

bool fits(const System& s, std::size_t lanes, std::size_t profile_nodes, std::string* why) {
  if (!available(why)) return false;
  std::size_t free_bytes = 0, total = 0;
  device::memory(free_bytes, total);
  const std::size_t need = bytes_needed(s, lanes, profile_nodes);
  if (need <= free_bytes) return true;
  if (why)
    *why = "a batch of " + std::to_string(lanes) + " crossings needs about " + std::to_string(mib(need)) +
           " MiB of device memory, the " + device::name() + " has " + std::to_string(mib(free_bytes)) + " MiB free";
  return false;
}

namespace {

/// One device allocation, freed with its owner.
class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(std::size_t bytes) : p_(device::allocate(bytes)) {}
  Buffer(Buffer&& o) noexcept : p_(std::exchange(o.p_, nullptr)) {}
  Buffer& operator=(Buffer&& o) noexcept {
    std::swap(p_, o.p_);
    return *this;
  }
  ~Buffer() {
    if (p_) device::release(p_);
  }
  void* get() const { return p_; }

 private:
  void* p_ = nullptr;
};

/// Device copies, kept alive together: upload() returns the device address
/// of a copy of src[0 .. count).
class Uploads {
 public:
  template <class T>
  T* upload(const T* src, std::size_t count) {
    buffers_.emplace_back(count * sizeof(T));
    if (count > 0) device::to_device(buffers_.back().get(), src, count * sizeof(T));
    return static_cast<T*>(buffers_.back().get());
  }
  template <class T>
  T* upload(const std::vector<T>& v) {
    return upload(v.data(), v.size());
  }
  template <class T>
  T* zeros(std::size_t count) {
    buffers_.emplace_back(count * sizeof(T));
    device::zero(buffers_.back().get(), count * sizeof(T));
    return static_cast<T*>(buffers_.back().get());
  }

 private:
  std::vector<Buffer> buffers_;
};

/// One batch on the device at a time (its memory is sized for the whole device).
std::mutex& device_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

/// The batch's constant data on the device, uploaded by the first run.
struct CrossingBatch::Resident {
  std::mutex mu;
  bool ready = false;
  Uploads uploads;
  step::StepView constant;  // the shared fields only
  double loop_seconds = 0.0;  // of the last run (under mu)
  LoopTimes times;            // likewise
};

CrossingBatch::CrossingBatch(const FastCrossingBatch& batch) : batch_(batch), resident_(std::make_unique<Resident>()) {}
CrossingBatch::~CrossingBatch() = default;

double CrossingBatch::loop_seconds() const {
  std::lock_guard lock(resident_->mu);
  return resident_->loop_seconds;
}

CrossingBatch::LoopTimes CrossingBatch::loop_times() const {
  std::lock_guard lock(resident_->mu);
  return resident_->times;
}

namespace {

/// The shared (lane-independent) fields of `h` pointed at device copies.
void upload_constant(const step::StepView& h, const lanes::LaneBatch& p, Uploads& up, step::StepView& d) {
  const int n = h.ns;
  std::size_t lower = 0, upper = 0;
  for (int i = 0; i < n; ++i) {
    lower = std::max(lower, h.factor.start[i] + static_cast<std::size_t>(i - h.factor.first[i]) + 1);
    upper = std::max(upper, h.factor.ustart[i] + static_cast<std::size_t>(h.factor.last[i] - i));
  }
  d.factor.first = up.upload(h.factor.first, static_cast<std::size_t>(n));
  d.factor.start = up.upload(h.factor.start, static_cast<std::size_t>(n));
  d.factor.lower = up.upload(h.factor.lower, lower);
  d.factor.last = up.upload(h.factor.last, static_cast<std::size_t>(n));
  d.factor.ustart = up.upload(h.factor.ustart, static_cast<std::size_t>(n));
  d.factor.upper = up.upload(h.factor.upper, std::max<std::size_t>(upper, 1));
  d.factor.inv_d = up.upload(h.factor.inv_d, static_cast<std::size_t>(n));
  d.factor.forward = {}, d.factor.backward = {};  // the CPU sweeps' rows: not on the device
  for (auto [from, to] : {std::pair{&h.K, &d.K}, std::pair{&h.C, &d.C}}) {
    const std::size_t nnz = static_cast<std::size_t>(from->start[n]);
    to->start = up.upload(from->start, static_cast<std::size_t>(n) + 1);
    to->col = up.upload(from->col, std::max<std::size_t>(nnz, 1));
    to->value = up.upload(from->value, std::max<std::size_t>(nnz, 1));
  }
  d.P = up.upload(h.P, static_cast<std::size_t>(h.nc * h.nc));
  d.coupled = up.upload(h.coupled, static_cast<std::size_t>(n) + 1);
  d.beam_w = up.upload(h.beam_w, static_cast<std::size_t>(p.beam_elements) + 1);
  d.beam_theta = up.upload(h.beam_theta, static_cast<std::size_t>(p.beam_elements) + 1);
}

/// The time loop on the device: set-up copied over, blocks of steps run,
/// the recorded entries copied back and replayed through p.after_step.
CrossingBatch::LoopTimes device_loop(CrossingBatch::Resident& res, lanes::LaneBatch& p,
                                     std::span<const System* const> systems, const CrossingOptions& options);

/// Adds the seconds of its lifetime to `to`.
class Stopwatch {
 public:
  explicit Stopwatch(double& to) : to_(to), t0_(std::chrono::steady_clock::now()) {}
  ~Stopwatch() { to_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }
  Stopwatch(const Stopwatch&) = delete;
  Stopwatch& operator=(const Stopwatch&) = delete;

 private:
  double& to_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace

std::vector<CrossingResult> CrossingBatch::run(std::span<const System* const> systems,
                                               std::span<const irregularity::Profile* const> profiles,
                                               const CrossingOptions& options) const {
  std::string why;
  if (!available(&why)) throw std::runtime_error("CUDA backend: " + why);
  return batch_.run_with_loop(systems, profiles, options,
                              [&](lanes::LaneBatch& p, std::span<const System* const> s) {
                                const auto t0 = std::chrono::steady_clock::now();
                                const LoopTimes times = device_loop(*resident_, p, s, options);
                                const std::chrono::duration<double> t = std::chrono::steady_clock::now() - t0;
                                std::lock_guard lock(resident_->mu);
                                resident_->loop_seconds = t.count();
                                resident_->times = times;
                              });
}

namespace {

CrossingBatch::LoopTimes device_loop(CrossingBatch::Resident& res, lanes::LaneBatch& p,
                                     std::span<const System* const> systems, const CrossingOptions& options) {
  CrossingBatch::LoopTimes times;
  StepData data;
  const step::StepView h = step_view(p, data);
  const std::size_t Lp = p.Lp, n1 = (p.ns + 1) * Lp, ns = p.ns;

  // The state entries the records read, over every lane's probes.
  std::vector<std::pair<int, int>> entries;
  for (const System* s : systems)
    for (const Probe& probe : s->probes())
      for (auto [i, w] : probe.weights.terms) {
        const bool vehicle = static_cast<std::size_t>(i) >= ns;
        entries.push_back({static_cast<int>(probe.quantity) + (vehicle ? 3 : 0),
                           vehicle ? i - static_cast<int>(ns) : i});
      }
  std::sort(entries.begin(), entries.end());
  entries.erase(std::unique(entries.begin(), entries.end()), entries.end());
  std::vector<int> rec_array, rec_row;
  for (auto [arr, row] : entries) {
    rec_array.push_back(arr);
    rec_row.push_back(row);
  }
  const std::size_t C = std::max<std::size_t>(entries.size(), 1);
  rec_array.resize(C, 0);  // a valid entry to point at when there is none
  rec_row.resize(C, 0);
  const long block = std::clamp<long>(static_cast<long>(kRecordBytes / (C * Lp * sizeof(double))), 1, kMaxBlockSteps);
  std::vector<int> steps(Lp);
  for (std::size_t l = 0; l < Lp; ++l) steps[l] = static_cast<int>(crossing_steps(*systems[l], options));

  std::lock_guard device_lock(device_mutex());
  std::optional<Stopwatch> uploading(std::in_place, times.uploads);
  {
    std::lock_guard lock(res.mu);
    if (!res.ready) {
      upload_constant(h, p, res.uploads, res.constant);
      res.ready = true;
    }
  }
  {  // out of memory: say so in the terms of the batch, before the runtime does
    std::size_t free_bytes = 0, total = 0;
    device::memory(free_bytes, total);
    const std::size_t need = 8 * (8 * n1 + data.d.size() + data.nodes.size() * 3) + 4 * data.i.size() +
                             static_cast<std::size_t>(block) * C * Lp * 8;
    if (need > free_bytes)
      throw std::runtime_error("CUDA backend: a batch of " + std::to_string(Lp) + " crossings needs " +
                               std::to_string(mib(need)) + " MiB of device memory, " + std::to_string(mib(free_bytes)) +
                               " MiB are free: use fewer lanes");
  }

  Uploads up;
  step::StepView d = h;
  const step::StepView& c = res.constant;
  d.factor = c.factor;
  d.K = c.K, d.C = c.C, d.P = c.P;
  d.coupled = c.coupled, d.beam_w = c.beam_w, d.beam_theta = c.beam_theta;
  d.vehicle_start = up.upload(p.vehicle_start);
  d.vehicle_col = up.upload(p.vehicle_col.data(), std::max<std::size_t>(p.vehicle_col.size(), 1));
  d.g_start = up.upload(p.g_start);
  d.g_col = up.upload(p.g_col.data(), std::max<std::size_t>(p.g_col.size(), 1));
  d.speed = up.upload(p.speed);
  d.gravity = up.upload(p.gravity);
  d.wheel_offset = up.upload(p.wheel_offset);
  d.wheel_mass = up.upload(p.wheel_mass);
  d.wheel_k = up.upload(p.wheel_k);
  d.wheel_c = up.upload(p.wheel_c);
  d.wheel_force = up.upload(p.wheel_force);
  d.wheel_exists = up.upload(p.wheel_exists);
  d.E = up.upload(p.E);
  d.G = up.upload(p.G);
  d.damage_dof = up.upload(p.damage_dof);
  d.damage_phi = up.upload(p.damage_phi);
  d.damage_lambda = up.upload(p.damage_lambda);
  d.K_vv = up.upload(p.K_vv);
  d.C_vv = up.upload(p.C_vv);
  d.A_vv_inv = up.upload(p.A_vv_inv);
  d.F_v = up.upload(p.F_v);
  d.nodes = up.upload(data.nodes);
  d.node_first = up.upload(data.node_first);
  d.node_count = up.upload(data.node_count);
  d.node_x0 = up.upload(data.node_x0);
  d.node_h = up.upload(data.node_h);
  d.u = up.upload(p.u);
  d.v = up.upload(p.v);
  d.a = up.upload(p.a);
  d.u_v = up.upload(p.u_v);
  d.v_v = up.upload(p.v_v);
  d.a_v = up.upload(p.a_v);
  d.pu = up.zeros<double>(5 * n1);
  d.pv = d.pu + n1;
  d.r = d.pv + n1;
  d.y = d.r + n1;
  d.un = d.y + n1;
  d.d = up.zeros<double>(data.d.size());
  d.i = up.zeros<std::int32_t>(data.i.size());
  d.failed = up.zeros<int>(Lp);

  device::Extras x;
  x.steps = up.upload(steps);
  x.failed_at = up.zeros<int>(Lp);
  x.nonfinite_at = up.zeros<int>(Lp);
  x.rec_array = up.upload(rec_array.data(), C);
  x.rec_row = up.upload(rec_row.data(), C);
  x.channels = static_cast<int>(entries.size());
  x.rec = up.zeros<double>(static_cast<std::size_t>(block) * C * Lp);

  std::vector<double> rec(static_cast<std::size_t>(block) * C * Lp);
  std::vector<int> failed_at(Lp), nonfinite_at(Lp);
  double* arrays[6] = {p.u.data(), p.v.data(), p.a.data(), p.u_v.data(), p.v_v.data(), p.a_v.data()};
  uploading.reset();
  {
    const Stopwatch w(times.kernels);
    device::predict(d);
  }
  for (long first = 1; first <= p.max_steps; first += block) {
    const long count = std::min(block, p.max_steps - first + 1);
    {
      const Stopwatch w(times.kernels);
      device::advance(d, x, first, count);
    }
    {
      const Stopwatch w(times.copies_back);
      device::to_host(rec.data(), x.rec, static_cast<std::size_t>(count) * C * Lp * sizeof(double));
      device::to_host(failed_at.data(), x.failed_at, Lp * sizeof(int));
      device::to_host(nonfinite_at.data(), x.nonfinite_at, Lp * sizeof(int));
    }
    const Stopwatch w(times.records);
    for (long s = 0; s < count; ++s) {
      const long step = first + s;
      for (std::size_t e = 0; e < entries.size(); ++e) {
        double* to = arrays[rec_array[e]] + static_cast<std::size_t>(rec_row[e]) * Lp;
        const double* from = rec.data() + (static_cast<std::size_t>(s) * C + e) * Lp;
        std::copy(from, from + Lp, to);
      }
      for (std::size_t l = 0; l < Lp; ++l) {
        p.failed[l] = failed_at[l] != 0 && failed_at[l] <= step;
        // What FastCrossingBatch's finiteness check reads: a non-finite
        // displacement where the device found one.
        if (nonfinite_at[l] == step) p.u[l] = std::numeric_limits<double>::quiet_NaN();
      }
      if (p.after_step) p.after_step(p.context, step, static_cast<double>(step) * p.dt);
    }
  }
  return times;
}

}  // namespace

#endif

}  // namespace cuda
}  // namespace driveby::vtbi
