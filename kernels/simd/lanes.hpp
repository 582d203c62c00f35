#pragma once
// What every lane kernel computes with: a "pack" of lanes (plain double for
// one lane, or an xsimd batch) and the few operations the kernels need on
// it, multiply-add included.
//
// Internal linkage on purpose. The lane kernels are compiled once per
// instruction set (kernels/vtbi/fast_solver_lanes.cpp), each object with its
// own -march; a template with external linkage instantiated in two of them
// (e.g. the double path, or an SSE pack used by both the AVX2 and the
// AVX-512 object) would be one symbol with two bodies, and the linker may keep
// the AVX-512 body for a caller running on a CPU without AVX-512. Everything
// here is therefore in an unnamed namespace: each object keeps its own copy.
// (tests/layering checks the objects for shared weak symbols.)
//
// Fused multiply-add: `madd<Fused>` is a*b + c rounded once when Fused, twice
// otherwise. A kernel picks Fused for its instruction set once and uses it
// for every pack width and for the scalar path, so a lane's result does not
// depend on the width of the pack it rides in.
#include <xsimd/xsimd.hpp>
#if defined(__FMA__) || defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace driveby::simd {
namespace {

template <class Pack>
struct Lanes {
  static constexpr std::size_t width = Pack::size;
  static Pack load(const double* p) { return Pack::load_unaligned(p); }
  static void store(double* p, const Pack& v) { v.store_unaligned(p); }
  /// p[index[k]] for each lane k.
  static Pack gather(const double* p, const std::int64_t* index) {
#if defined(__AVX512F__)
    if constexpr (Pack::size == 8)
      return _mm512_mask_i64gather_pd(_mm512_setzero_pd(), 0xFF, _mm512_loadu_si512(index), p, 8);
#endif
#if defined(__AVX2__)
    if constexpr (Pack::size == 4)
      return _mm256_i64gather_pd(p, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(index)), 8);
#endif
    alignas(64) double tmp[Pack::size];
    for (std::size_t k = 0; k < Pack::size; ++k) tmp[k] = p[index[k]];
    return Pack::load_aligned(tmp);
  }
  /// p[index[k]] = v[k]; the indices of one call are distinct.
  static void scatter(double* p, const std::int64_t* index, const Pack& v) {
#if defined(__AVX512F__)
    if constexpr (Pack::size == 8) return _mm512_i64scatter_pd(p, _mm512_loadu_si512(index), v, 8);
#endif
    alignas(64) double tmp[Pack::size];
    v.store_aligned(tmp);
    for (std::size_t k = 0; k < Pack::size; ++k) p[index[k]] = tmp[k];
  }
};

template <>
struct Lanes<double> {
  static constexpr std::size_t width = 1;
  static double load(const double* p) { return *p; }
  static void store(double* p, double v) { *p = v; }
  static double gather(const double* p, const std::int64_t* index) { return p[*index]; }
  static void scatter(double* p, const std::int64_t* index, double v) { p[*index] = v; }
};

/// a * b + c, fused (one rounding) when Fused. The packs call the
/// instructions by name: xsimd 8 leaves an AVX-512 fma unfused.
template <bool Fused, class T>
inline T madd(const T& a, const T& b, const T& c) {
  if constexpr (!Fused) {
    return a * b + c;
  } else if constexpr (std::is_same_v<T, double>) {
    return std::fma(a, b, c);
#if defined(__AVX512F__)
  } else if constexpr (T::size == 8) {
    return _mm512_fmadd_pd(a, b, c);
#endif
#if defined(__FMA__)
  } else if constexpr (T::size == 4) {
    return _mm256_fmadd_pd(a, b, c);
  } else if constexpr (T::size == 2) {
    return _mm_fmadd_pd(a, b, c);
#endif
  } else {
    static_assert(!Fused || std::is_same_v<T, double>, "no fused multiply-add for this pack");
    return a * b + c;
  }
}

/// c - a * b, fused when Fused.
template <bool Fused, class T>
inline T nmadd(const T& a, const T& b, const T& c) {
  if constexpr (!Fused) {
    return c - a * b;
  } else if constexpr (std::is_same_v<T, double>) {
    return std::fma(-a, b, c);
#if defined(__AVX512F__)
  } else if constexpr (T::size == 8) {
    return _mm512_fnmadd_pd(a, b, c);
#endif
#if defined(__FMA__)
  } else if constexpr (T::size == 4) {
    return _mm256_fnmadd_pd(a, b, c);
  } else if constexpr (T::size == 2) {
    return _mm_fnmadd_pd(a, b, c);
#endif
  } else {
    static_assert(!Fused || std::is_same_v<T, double>, "no fused multiply-add for this pack");
    return c - a * b;
  }
}

}  // namespace
}  // namespace driveby::simd
