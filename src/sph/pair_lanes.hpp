#pragma once
// Internal: SPH pair sums eight neighbours at a time (PBF's constraint passes, the density pass):
// the cubic spline without branches, and neighbour data read as 16-byte records and transposed.
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "../collision/simd.hpp"
#include "hemo/kernels.hpp"

namespace hemo::detail::sph_lanes {

using simd::f8;
using simd::splat;

alignas(16) inline constexpr float kZeroRecord[4] = {0.0f, 0.0f, 0.0f, 0.0f};
/// Record offsets of eight consecutive records (load_records on an array in list order).
inline constexpr std::uint32_t kLanes[8] = {0, 1, 2, 3, 4, 5, 6, 7};

inline float hsum(f8 v) {
  float s = 0.0f;
  for (int k = 0; k < 8; ++k) s += v[k];
  return s;
}

/// The lane sums of eight vectors at once: lane k of the result is v[k]'s sum, by a tree of
/// pairwise sums (six horizontal adds, a swap of halves and one add: ~9 instructions, where eight
/// hsum calls are ~15 each, their adds in one dependent chain).
inline f8 hsum8(const f8 (&v)[8]) {
#if defined(__AVX__)
  auto m = [](const f8& a) { return reinterpret_cast<__m256>(a); };
  const __m256 t0 = _mm256_hadd_ps(m(v[0]), m(v[1])), t1 = _mm256_hadd_ps(m(v[2]), m(v[3]));
  const __m256 t2 = _mm256_hadd_ps(m(v[4]), m(v[5])), t3 = _mm256_hadd_ps(m(v[6]), m(v[7]));
  // u0: lanes 0-3 the sums of v[0..3]'s low halves, lanes 4-7 those of their high halves.
  const __m256 u0 = _mm256_hadd_ps(t0, t1), u1 = _mm256_hadd_ps(t2, t3);
  const __m256 lo = _mm256_permute2f128_ps(u0, u1, 0x20), hi = _mm256_permute2f128_ps(u0, u1, 0x31);
  return reinterpret_cast<f8>(_mm256_add_ps(lo, hi));
#else
  f8 r;
  for (int k = 0; k < 8; ++k) r[k] = hsum(v[k]);
  return r;
#endif
}

/// The cubic spline's W and gradient factor g (grad W = g (x_i - x_j)) in eight lanes, without
/// branches: both pieces evaluated and blended (as CubicSplineKernel::value_and_gradient).
struct SplineLanes {
  f8 k, k_hh, k6_h, inv_h;
  explicit SplineLanes(const CubicSplineKernel& W)
      : k(splat(W.value_at_zero())),
        k_hh(splat(W.value_at_zero() * W.inverse_support() * W.inverse_support())),
        k6_h(splat(-6.0f * W.value_at_zero() * W.inverse_support())),
        inv_h(splat(W.inverse_support())) {}
  void eval(f8 r, f8& w, f8& g) const {
    const f8 q = r * inv_h;
    const f8 a = simd::vmax(1.0f - q, splat(0.0f));
    const f8 w_in = k * (6.0f * q * q * (q - 1.0f) + 1.0f), w_out = 2.0f * k * a * a * a;
    const f8 g_in = k_hh * (18.0f * q - 12.0f);
    const f8 g_out = k6_h * a * a / simd::vmax(r, splat(1e-30f));
    const auto inner = q <= 0.5f;
    w = inner ? w_in : w_out;
    g = inner ? g_in : g_out;
  }
};

/// The records at p[0..7] (four floats each) in eight lanes.
inline void load_record_lanes(const float* const (&p)[8], f8& x, f8& y, f8& z, f8& w) {
#if defined(__AVX__)
  const __m256 r0 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(p[0])), _mm_loadu_ps(p[4]), 1);
  const __m256 r1 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(p[1])), _mm_loadu_ps(p[5]), 1);
  const __m256 r2 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(p[2])), _mm_loadu_ps(p[6]), 1);
  const __m256 r3 = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(p[3])), _mm_loadu_ps(p[7]), 1);
  const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpackhi_ps(r0, r1);  // x0 x1 y0 y1 | x4 x5 y4 y5, z.. w..
  const __m256 t2 = _mm256_unpacklo_ps(r2, r3), t3 = _mm256_unpackhi_ps(r2, r3);
  x = reinterpret_cast<f8>(_mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0)));
  y = reinterpret_cast<f8>(_mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2)));
  z = reinterpret_cast<f8>(_mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0)));
  w = reinterpret_cast<f8>(_mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2)));
#else
  for (int l = 0; l < 8; ++l) x[l] = p[l][0], y[l] = p[l][1], z[l] = p[l][2], w[l] = p[l][3];
#endif
}

/// x, y, z and w of the len (1..8) records rec[idx[l]] (four floats each) in eight lanes; lanes
/// from len on read the all-zero record `zero`. One 16-byte load per record and a transpose,
/// where four gathers cost several times more on the machines measured (AMD EPYC).
inline void load_records(const float* rec, const std::uint32_t* idx, std::uint32_t len, const float* zero, f8& x, f8& y,
                         f8& z, f8& w) {
  const float* p[8];
  for (std::uint32_t l = 0; l < 8; ++l) p[l] = l < len ? rec + 4 * static_cast<std::size_t>(idx[l]) : zero;
  load_record_lanes(p, x, y, z, w);
}

/// The first len (1..8) values at `in` in lanes 0..len-1, zeros beyond. `readable`: how many
/// floats from `in` on may be read (at least len); from eight on, one whole load with the lanes
/// past len cleared (filling lanes one by one, then reading them as a vector, stalled on the
/// stores), else simd::load_n (the array's end).
inline f8 load_lanes(const float* in, std::uint32_t len, std::size_t readable) {
  if (len == 8) return simd::load(in);
  if (readable >= 8) {
    const f8 lane{0, 1, 2, 3, 4, 5, 6, 7};
    return lane < static_cast<float>(len) ? simd::load(in) : f8{};
  }
  return simd::load_n(in, len);
}

/// Akinci's adhesion kernel in eight lanes (AdhesionKernel::value): 0.007 / h^3.25
/// (-4 r^2 / h + 6 r - 2 h)^(1/4) on (h/2, h), zero elsewhere.
struct AdhesionLanes {
  f8 k, h, half_h;
  explicit AdhesionLanes(const AdhesionKernel& A)
      : k(splat(A.coefficient())), h(splat(A.support())), half_h(splat(0.5f * A.support())) {}
  /// r and r2 = r^2 of each lane.
  f8 value(f8 r, f8 r2) const {
    const f8 poly = simd::vmax(-4.0f * r2 / h + 6.0f * r - 2.0f * h, splat(0.0f));
    return (r < h) & (r > half_h) ? k * simd::vsqrt(simd::vsqrt(poly)) : splat(0.0f);
  }
};

/// The first len (1..8) lanes of v to out (a masked store: nothing beyond out[len - 1] is touched).
inline void store_lanes(float* out, f8 v, std::uint32_t len) {
  if (len == 8) {
    std::memcpy(out, &v, sizeof v);
    return;
  }
#if defined(__AVX__)
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i on = _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(len)), lane);
  _mm256_maskstore_ps(out, on, reinterpret_cast<__m256>(v));
#else
  for (std::uint32_t l = 0; l < len; ++l) out[l] = v[l];
#endif
}


/// sum_k w_k W(|x_i - x_k|) over the records rec[idx[k]] (x, y, z, w) for k in [begin, end), eight
/// at a time, in lanes (the caller sums them). If g_out is not null, per pair to g_out[k]: the
/// gradient factor g (grad W = g x_ik), or with eps2 >= 0 the Morris viscosity's factor
/// w_k g r^2 / (r^2 + eps2) (x_ik . grad W = g r^2), so that the viscosity pass needs no positions.
/// A partial last block is stored whole where g_out[k .. k + 8) lies below g_limit (the caller's
/// later pairs overwrite what lies past `end`): a masked store costs several times more on AMD.
/// Always inlined: GCC kept it a call, two per particle with its setup each time, and inlined its
/// tests of g_out and eps2 are made once per pass (cachegrind over a still-liver pour on one
/// thread: the density pass 401M -> 341M instructions).
[[gnu::always_inline]] inline f8 kernel_sum(const float* rec, const std::uint32_t* idx, std::uint32_t begin,
                                            std::uint32_t end, f8 xi, f8 yi, f8 zi, const SplineLanes& W,
                                            float* g_out, float eps2 = -1.0f, std::uint32_t g_limit = 0) {
  f8 sum{};
  for (std::uint32_t k = begin; k < end; k += 8) {
    const std::uint32_t len = std::min<std::uint32_t>(8, end - k);
    f8 xj, yj, zj, wj;  // wj zero beyond len
    load_records(rec, idx + k, len, kZeroRecord, xj, yj, zj, wj);
    const f8 dx = xi - xj, dy = yi - yj, dz = zi - zj;
    const f8 r2 = dx * dx + dy * dy + dz * dz;
    f8 w, g;
    W.eval(simd::vsqrt(r2), w, g);
    sum += wj * w;
    if (g_out) store_lanes(g_out + k, eps2 >= 0.0f ? wj * g * r2 / (r2 + eps2) : g, k + 8 <= g_limit ? 8 : len);
  }
  return sum;
}

}  // namespace hemo::detail::sph_lanes
