// HugePageAllocator: 2 MiB-aligned storage for large arrays (where the kernel
// may back it with transparent huge pages), ordinary 64-byte-aligned storage
// below that; a vector with it behaves as any other.
#include "kernels/common/huge_page_allocator.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <vector>

namespace {

std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }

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
