// HugePageAllocator: 2 MiB-aligned storage for large arrays (where the kernel
// may back it with transparent huge pages), ordinary 64-byte-aligned storage
// below that; a vector with it behaves as any other.
#include "kernels/common/huge_page_allocator.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <numeric>
#include <vector>

#if defined(__linux__)
#include <malloc.h>
#include <unistd.h>
#endif

namespace {

std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }

#if defined(__linux__)
/// This process's resident memory [bytes] (/proc/self/statm, second field).
std::size_t resident_bytes() {
  std::ifstream in("/proc/self/statm");
  std::size_t size = 0, resident = 0;
  in >> size >> resident;
  return resident * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}
#endif

}  // namespace

TEST(HugePageAllocator, LargeArraysStartOnA2MiBBoundarySmallOnesOnACacheLine) {
  using Vector = std::vector<double, driveby::HugePageAllocator<double>>;
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  for (std::size_t n : {std::size_t{1}, std::size_t{1000}, kHuge / sizeof(double) - 1}) {
    Vector v(n, 1.5);
    EXPECT_EQ(address(v.data()) % 64, 0u) << n;
  }
  for (std::size_t n : {kHuge / sizeof(double), 3 * kHuge / sizeof(double) + 7}) {
    Vector v(n);
    std::iota(v.begin(), v.end(), 0.0);
    EXPECT_EQ(address(v.data()) % kHuge, 0u) << n;
    EXPECT_EQ(v.back(), static_cast<double>(n - 1));
    Vector copy = v;  // a second allocation, freed with the first
    EXPECT_EQ(copy, v);
  }
}

#if defined(__linux__)
TEST(HugePageAllocator, LargeArraysGoBackToTheSystemWhenFreed) {
  // With the heap settings of apps/cli/main.cpp (freed memory up to 256 MiB kept
  // for the next crossing), a 16 MiB array from the heap would stay resident
  // after it is freed; mapped on its own, it goes back at once. A study that
  // frees and takes such arrays batch after batch must not grow.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  constexpr std::size_t kBytes = std::size_t{16} << 20;
  const std::size_t before = resident_bytes();
  for (int round = 0; round < 3; ++round) {
    std::vector<double, driveby::HugePageAllocator<double>> v(kBytes / sizeof(double), 1.0);
    EXPECT_GE(resident_bytes(), before + kBytes / 2) << "the array was not touched";
  }
  EXPECT_LT(resident_bytes(), before + kBytes / 4);
}
#endif
