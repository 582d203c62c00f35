#pragma once
// Internal to the engine (run_study and detail::Context::run), not part of
// its interface (engine.hpp).
#include <atomic>
#include <exception>
#include <mutex>

namespace driveby::montecarlo::detail {

/// The first exception of the tasks it guards. An exception that reaches TBB
/// cancels the group it escapes from and every algorithm nested in that
/// group's tasks: a parallel_for then skips the iterations not yet started,
/// and a crossing batch running on another thread went on with lanes never
/// set up (a segfault in FastCrossingBatch::run_impl). So none reaches TBB:
/// the first is kept, the caller schedules no more work, the work in flight
/// ends normally, and the exception is rethrown once every task is done.
class FirstFailure {
 public:
  template <class F>
  void guard(F&& f) noexcept {
    try {
      f();
    } catch (...) {
      std::lock_guard lock(mu_);
      if (!first_) first_ = std::current_exception();
      failed_.store(true);
    }
  }
  bool failed() const { return failed_.load(); }
  void rethrow() const {
    if (first_) std::rethrow_exception(first_);
  }

 private:
  std::mutex mu_;
  std::exception_ptr first_;
  std::atomic<bool> failed_{false};
};

}  // namespace driveby::montecarlo::detail
