#pragma once
// An allocator for the few large arrays the fast solver's step reads every
// time (the inverse block between coupled DOFs, 16 MB for the paper's model,
// read at random; the lane kernel's scratch, walked whole, which its caller
// reserves to a huge page at least): aligned to 2 MiB and, on Linux, marked
// for transparent huge pages (madvise(MADV_HUGEPAGE), which is what the
// kernel's default "madvise" mode waits for). The step then misses the TLB
// far less (8 pages of 2 MiB against 4,096 of 4 KiB for the inverse), and
// the first touch faults 8 times, not 4,096 (each fault costs microseconds in
// a VM). Where the kernel refuses, it is ordinary memory: nothing depends on
// getting huge pages.
//
// On Linux a large array is mapped on its own (mmap) and unmapped when freed,
// not taken from the heap: driveby keeps freed heap memory for the next
// crossing (mallopt in apps/cli/main.cpp), and 2 MiB-aligned blocks freed there
// could not always serve the next aligned request, so a study's memory grew
// with its batches (the per-rank peak memory test saw +3 MB from 500 to 5,000
// samples).
#include <cstddef>
#include <cstdint>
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
    // Room to round the bytes up to whole huge pages, plus one, without overflow.
    if (n > (static_cast<std::size_t>(-1) - 2 * kHugePage) / sizeof(T)) throw std::bad_array_new_length();
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHugePage) return static_cast<T*>(::operator new(bytes, kSmallAlign));
    const std::size_t rounded = whole_pages(bytes);
#if defined(__linux__)
    // One huge page more than needed, then the unaligned head and tail given back.
    void* raw = mmap(nullptr, rounded + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) throw std::bad_alloc();
    const std::uintptr_t at = reinterpret_cast<std::uintptr_t>(raw);
    const std::uintptr_t aligned = (at + kHugePage - 1) / kHugePage * kHugePage;
    if (aligned > at) munmap(raw, aligned - at);
    const std::uintptr_t end = at + rounded + kHugePage;
    if (end > aligned + rounded) munmap(reinterpret_cast<void*>(aligned + rounded), end - (aligned + rounded));
    void* p = reinterpret_cast<void*>(aligned);
#if defined(MADV_HUGEPAGE)
    (void)madvise(p, rounded, MADV_HUGEPAGE);
#endif
#else
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (!p) throw std::bad_alloc();
#endif
    return static_cast<T*>(p);
  }

  void deallocate(T* p, std::size_t n) noexcept {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHugePage) return ::operator delete(p, kSmallAlign);
#if defined(__linux__)
    munmap(p, whole_pages(bytes));
#else
    std::free(p);
#endif
  }

  template <class U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }

 private:
  static std::size_t whole_pages(std::size_t bytes) { return (bytes + kHugePage - 1) / kHugePage * kHugePage; }
};

}  // namespace driveby
