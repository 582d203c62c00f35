#pragma once
// y = -(K x + C z) for many right-hand sides at once (the lanes, `stride`
// doubles per row), with the rows taken kRowSlice at a time so that a step
// of the loop carries kRowSlice independent multiply-add chains instead of
// one. Rows of one slice have the same number of non-zeros in K and in C
// (rows are grouped by those counts; order inside a row is unchanged), so a
// row's sum is the same chain, term for term, as over its CSR row: the
// product's bits do not depend on the slicing. The last slice of a group is
// filled with rows of no terms that write the zero row `rows`.
#include "kernels/linalg/csr_view.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace driveby::linalg {

constexpr int kRowSlice = 4;
constexpr int kSliceWindow = 128;

struct RowSlices {
  struct Slice {
    std::int64_t row[kRowSlice];  // row * stride
    int k_terms = 0, c_terms = 0; // per row
    std::size_t first = 0;        // k_terms * kRowSlice K terms, then c_terms * kRowSlice C terms, term-major
  };
  std::vector<Slice> slices;
  std::vector<double> value;
  // column * stride. 32 bits, so that one 8-byte load reads two of them: a
  // term of the product is one load of x and one multiply-add, and the loop
  // is bound by its loads (a term's value, offset and x, three loads, took
  // 7.0 us at 8 lanes against 4.2 for the one of x alone).
  std::vector<std::uint32_t> offset;
};

/// The slices of rows [0, rows) of K and C (stride: doubles per row of x, z, y).
/// Throws std::length_error where (rows + 1) * stride does not fit the offsets.
RowSlices slice_rows(const CsrView& K, const CsrView& C, int rows, std::int64_t stride);

}  // namespace driveby::linalg
