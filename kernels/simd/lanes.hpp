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
#include <cstring>
#include <type_traits>
#include <utility>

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
  /// Pack(p[0]), ..., Pack(p[N-1]) from one load per four (then two, one)
  /// of them, spread by shuffles: for loops whose bound is the loads, not
  /// the shuffle ports. (GCC's vector shuffles rather than the intrinsics,
  /// whose undefined upper halves draw false "may be used uninitialized"
  /// warnings.)
  template <int N>
  static void broadcast(const double* p, Pack (&out)[N]) {
    broadcast_from<0>(p, out);
  }
  using Mask = typename Pack::batch_bool_type;
  static Pack select(const Mask& m, const Pack& a, const Pack& b) { return xsimd::select(m, a, b); }
  static Pack floor(const Pack& x) {
#if defined(__AVX512F__)
    // xsimd's, by way of _mm512_undefined_pd, draws a false "may be used
    // uninitialized" from GCC 12.
    if constexpr (Pack::size == 8) return _mm512_maskz_roundscale_pd(0xFF, x, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
#endif
    return xsimd::floor(x);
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

 private:
  using Register = typename Pack::register_type;
  template <int At, int N>
  static void broadcast_from(const double* p, Pack (&out)[N]) {
    if constexpr (N - At >= 4) {
      using Four = double __attribute__((vector_size(4 * sizeof(double))));
      Four v;
      std::memcpy(&v, p + At, sizeof v);
      spread<At>(v, out, std::make_index_sequence<4>{}, std::make_index_sequence<width>{});
      broadcast_from<At + 4>(p, out);
    } else if constexpr (N - At >= 2) {
      using Two = double __attribute__((vector_size(2 * sizeof(double))));
      Two v;
      std::memcpy(&v, p + At, sizeof v);
      spread<At>(v, out, std::make_index_sequence<2>{}, std::make_index_sequence<width>{});
      broadcast_from<At + 2>(p, out);
    } else if constexpr (N - At == 1) {
      out[At] = Pack(p[At]);
    }
  }
  /// out[At + j] = every lane v[j].
  template <int At, class V, int N, std::size_t... J, class Lane>
  static void spread(const V& v, Pack (&out)[N], std::index_sequence<J...>, Lane lanes) {
    ((out[At + J] = splat<J>(v, lanes)), ...);
  }
  template <std::size_t J, class V, std::size_t... I>
  static Pack splat(const V& v, std::index_sequence<I...>) {
    return Pack((Register)__builtin_shufflevector(v, v, (J + 0 * I)...));
  }
};

template <>
struct Lanes<double> {
  static constexpr std::size_t width = 1;
  static double load(const double* p) { return *p; }
  static void store(double* p, double v) { *p = v; }
  template <int N>
  static void broadcast(const double* p, double (&out)[N]) {
    for (int q = 0; q < N; ++q) out[q] = p[q];
  }
  using Mask = bool;
  static double select(bool m, double a, double b) { return m ? a : b; }
  static double floor(double x) { return std::floor(x); }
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
