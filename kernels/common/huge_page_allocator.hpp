#pragma once
// An allocator for the few large arrays the fast solver's step reads every
// time (the inverse block between coupled DOFs, 16 MB for the paper's model,
// read at random; the lane kernel's scratch, walked whole, which its caller
// reserves to a huge page at least): aligned to 2 MiB and, on Linux, marked
// for transparent huge pages
// (madvise(MADV_HUGEPAGE), which is what the kernel's default "madvise" mode
// waits for). The random gathers then miss the TLB far less (8 pages of 2 MiB
// against 4,096 of 4 KiB), and the first touch faults 8 times, not 4,096
// (each fault costs microseconds in a VM). Where the kernel refuses, it is an
// ordinary aligned allocation: nothing depends on getting huge pages.
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace driveby {

template <class T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr std::size_t kHugePage = std::size_t{2} << 20;
  /// Below a huge page: a cache line (or T's own alignment, if larger).
  static constexpr std::align_val_t kSmallAlign{alignof(T) > 64 ? alignof(T) : 64};

  HugePageAllocator() noexcept = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

  T* allocate(std::size_t n) {
    // Room to round the bytes up to a whole huge page without overflow.
    if (n > (static_cast<std::size_t>(-1) - kHugePage) / sizeof(T)) throw std::bad_array_new_length();
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHugePage) return static_cast<T*>(::operator new(bytes, kSmallAlign));
    const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    (void)madvise(p, rounded, MADV_HUGEPAGE);
#endif
    return static_cast<T*>(p);
  }

  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < kHugePage) ::operator delete(p, kSmallAlign);
    else std::free(p);
  }

  template <class U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }
};

}  // namespace driveby
