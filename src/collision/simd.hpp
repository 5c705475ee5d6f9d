#pragma once
// Internal: eight-lane float vectors for the narrow phase, the boundary binning and the neighbour
// lists, written with the GCC / Clang vector extension so that the same code compiles to one AVX
// register (x86-64-v3) or two SSE registers (x86-64-v2) without run-time dispatch.
#include <cstdint>
#include <cstring>
#if defined(__AVX__)
#include <immintrin.h>
#endif

// Without AVX, GCC notes that returning a 32-byte vector would change the ABI: these are inline
// functions of one library built with one set of flags, so no such call crosses an ABI boundary.
#if defined(__GNUC__) && !defined(__clang__) && !defined(__AVX__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace hemo::detail::simd {

typedef float f8 __attribute__((vector_size(32)));
typedef std::int32_t i8 __attribute__((vector_size(32)));

inline f8 load(const float* p) {
  f8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
/// Lanes p[0..len) (len 0..8), zero from len on: the last block of an array, whose end a full
/// load would read past.
inline f8 load_n(const float* p, std::uint32_t len) {
  f8 v{};
  std::memcpy(&v, p, len * sizeof(float));
  return v;
}
inline f8 splat(float s) { return f8{s, s, s, s, s, s, s, s}; }
inline f8 vmin(f8 a, f8 b) { return a < b ? a : b; }
inline f8 vmax(f8 a, f8 b) { return a > b ? a : b; }
inline f8 vabs(f8 a) { return a < 0.0f ? -a : a; }
inline f8 vsqrt(f8 a) {
#if defined(__AVX__)
  return reinterpret_cast<f8>(_mm256_sqrt_ps(reinterpret_cast<__m256>(a)));
#else
  for (int k = 0; k < 8; ++k) a[k] = __builtin_sqrtf(a[k]);
  return a;
#endif
}
/// Bit k set where lane k of the comparison result m is true (all ones).
inline unsigned mask(i8 m) {
#if defined(__AVX__)
  return static_cast<unsigned>(_mm256_movemask_ps(reinterpret_cast<__m256>(m)));
#else
  unsigned r = 0;
  for (int k = 0; k < 8; ++k) r |= static_cast<unsigned>(m[k] != 0) << k;
  return r;
#endif
}

#if defined(__AVX2__)
/// For each 8-bit lane mask, the lane indices of its set bits, left-packed.
struct LeftPackTable {
  alignas(32) std::uint32_t lanes[256][8];
  constexpr LeftPackTable() : lanes{} {
    for (int m = 0; m < 256; ++m) {
      int k = 0;
      for (int b = 0; b < 8; ++b)
        if (m & (1 << b)) lanes[m][k++] = static_cast<std::uint32_t>(b);
    }
  }
};
inline constexpr LeftPackTable kLeftPack{};
#endif

/// Appends base + k for every bit k of `lanes` (8 bits), in order, without a branch per lane:
/// all eight slots from `out` on may be written. Returns the new end.
inline std::uint32_t* append_lanes(std::uint32_t* out, std::uint32_t base, unsigned lanes) {
#if defined(__AVX2__)
  const __m256i idx = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(base)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(kLeftPack.lanes[lanes]));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out), _mm256_permutevar8x32_epi32(idx, perm));
  return out + __builtin_popcount(lanes);
#else
  for (std::uint32_t k = 0; k < 8; ++k) {
    *out = base + k;
    out += (lanes >> k) & 1u;
  }
  return out;
#endif
}

/// Stores the lanes of v whose bits are set in `lanes` (8 bits), in order, from out on, without a
/// branch per lane: all eight slots from `out` on may be written.
inline void compress_store(float* out, f8 v, unsigned lanes) {
#if defined(__AVX2__)
  const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(kLeftPack.lanes[lanes]));
  _mm256_storeu_ps(out, _mm256_permutevar8x32_ps(reinterpret_cast<__m256>(v), perm));
#else
  for (std::uint32_t k = 0; k < 8; ++k) {
    *out = v[k];
    out += (lanes >> k) & 1u;
  }
#endif
}

}  // namespace hemo::detail::simd
