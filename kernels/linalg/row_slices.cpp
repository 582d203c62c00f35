#include "kernels/linalg/row_slices.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

namespace driveby::linalg {

RowSlices slice_rows(const CsrView& K, const CsrView& C, int rows, std::int64_t stride) {
  RowSlices s;
  const std::int64_t zero_row = static_cast<std::int64_t>(rows) * stride;
  if (rows < 0 || stride < 1 || zero_row + stride > std::int64_t{std::numeric_limits<std::uint32_t>::max()})
    throw std::length_error("slice_rows: " + std::to_string(rows) + " rows of " + std::to_string(stride) +
                            " doubles do not fit 32-bit offsets");
  for (int window = 0; window < rows; window += kSliceWindow) {
    std::map<std::pair<int, int>, std::vector<int>> groups;  // (K terms, C terms) -> rows, ascending
    for (int i = window; i < std::min(rows, window + kSliceWindow); ++i)
      groups[{K.start[i + 1] - K.start[i], C.start[i + 1] - C.start[i]}].push_back(i);
    for (const auto& [terms, members] : groups) {
      for (std::size_t at = 0; at < members.size(); at += kRowSlice) {
        RowSlices::Slice slice;
        slice.k_terms = terms.first;
        slice.c_terms = terms.second;
        slice.first = s.value.size();
        int member[kRowSlice];
        for (int q = 0; q < kRowSlice; ++q) {
          member[q] = at + q < members.size() ? members[at + q] : -1;
          slice.row[q] = member[q] >= 0 ? member[q] * stride : zero_row;
        }
        for (const auto& [M, count] : {std::pair{&K, terms.first}, std::pair{&C, terms.second}})
          for (int j = 0; j < count; ++j)
            for (int q = 0; q < kRowSlice; ++q) {
              const bool real = member[q] >= 0;
              const int k = real ? M->start[member[q]] + j : 0;
              s.value.push_back(real ? M->value[k] : 0.0);
              s.offset.push_back(static_cast<std::uint32_t>(real ? M->col[k] * stride : zero_row));
            }
        s.slices.push_back(slice);
      }
    }
  }
  return s;
}

}  // namespace driveby::linalg
