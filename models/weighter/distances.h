// speechface models, inside the weigher: Eq. 5 over the blocked codebook, one codeword per SIMD lane,
// written once for any lane count (GCC vector extensions: KB = 8, one AVX register or two SSE ones;
// KB = 16, one AVX-512 register) and built per ISA by the clone sets of kernels.h. The helpers are
// inlined into each clone (so built for its target). Internal.
#pragma once

#include "kernels.h"

namespace speechface::models::detail {

// Helpers of the cloned kernels below, inlined into each clone (so built for its target).
// The smallest of eight lanes, NaN lanes (a corrupt codeword) never counting: NaN -> +inf, then a
// three-step shuffle tree.
template <int KB, class V = typename Lanes<KB>::F>
SF_INLINE inline float lane_minimum(V m) {
  const V inf = V{} + std::numeric_limits<float>::infinity();
  m = m < inf ? m : inf;
  V t;
  if constexpr (KB == 16) {
    t = __builtin_shufflevector(m, m, 8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7);
    m = t < m ? t : m;
    t = __builtin_shufflevector(m, m, 4, 5, 6, 7, 0, 1, 2, 3, 12, 13, 14, 15, 8, 9, 10, 11);
    m = t < m ? t : m;
    t = __builtin_shufflevector(m, m, 2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13);
    m = t < m ? t : m;
    t = __builtin_shufflevector(m, m, 1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14);
  } else {
    static_assert(KB == 8, "blocks of 8 or 16 codewords");
    t = __builtin_shufflevector(m, m, 4, 5, 6, 7, 0, 1, 2, 3);
    m = t < m ? t : m;
    t = __builtin_shufflevector(m, m, 2, 3, 0, 1, 6, 7, 4, 5);
    m = t < m ? t : m;
    t = __builtin_shufflevector(m, m, 1, 0, 3, 2, 5, 4, 7, 6);
  }
  m = t < m ? t : m;
  return m[0];
}
// The smallest of each half of sixteen lanes, in lanes 0 and 8 (NaN lanes never counting): the tree
// of lane_minimum without its step across the halves.
SF_INLINE inline Lanes<16>::F half_minima(Lanes<16>::F m) {
  using V = Lanes<16>::F;
  const V inf = V{} + std::numeric_limits<float>::infinity();
  m = m < inf ? m : inf;
  V t = __builtin_shufflevector(m, m, 4, 5, 6, 7, 0, 1, 2, 3, 12, 13, 14, 15, 8, 9, 10, 11);
  m = t < m ? t : m;
  t = __builtin_shufflevector(m, m, 2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13);
  m = t < m ? t : m;
  t = __builtin_shufflevector(m, m, 1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14);
  return t < m ? t : m;
}
// Eq. 5's k-th term for the eight codewords of a block (p: its blocked LSFs): h_k |w_k - L_ik|.
template <int KB, class V = typename Lanes<KB>::F, class VI = typename Lanes<KB>::I>
SF_INLINE inline V eq5_term(const float* p, int k, const float* w, const float* h) {
  V l;
  std::memcpy(&l, p + k * KB, sizeof l);
  const V diff = w[k] - l;
  return h[k] * reinterpret_cast<V>(reinterpret_cast<VI>(diff) & (VI{} + 0x7fffffff));
}

// Eq. 5 over the blocked layout, one codeword per lane: d_i = sum_k h_k |w_k - L_ik|, term by term in
// k order, for all n_blocks blocks (the full pass). out: d[b * kB ..] and block_min[u], the smallest
// of each eight positions (NaN lanes never count); returns the smallest distance. Real-time safe. The
// 8-wide one built for x86-64-v4, x86-64-v3 (AVX2 + FMA) and plain x86-64, the 16-wide one for
// x86-64-v4 and plain, and picked at load time by what the CPU supports.
template <int KB>
SF_INLINE inline float all_distances_impl(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h,
                                          float* d, float* block_min) noexcept {
  using vf = typename Lanes<KB>::F;
  constexpr int kB = KB;
  vf lane_min = vf{} + FLT_MAX;
  auto finish_block = [&](int64_t b, vf acc) SF_INLINE {
    std::memcpy(d + b * kB, &acc, sizeof acc);
    lane_min = acc < lane_min ? acc : lane_min;
    if constexpr (KB == 16) {  // the minimum of each half (eight positions: the selection's unit)
      const vf h = half_minima(acc);
      block_min[2 * b] = h[0];
      block_min[2 * b + 1] = h[8];
    } else {
      block_min[b] = lane_minimum<KB>(acc);
    }
  };
  auto term = [&](const float* p, int k) SF_INLINE { return eq5_term<KB>(p, k, w, h); };
  int64_t b = 0;
  // Four blocks at a time: four independent accumulation chains hide the add latency (more chains
  // only add registers).
  for (; b + 4 <= n_blocks; b += 4) {
    const float* p0 = blocked + b * order * kB;
    const float* p1 = p0 + order * kB;
    const float* p2 = p1 + order * kB;
    const float* p3 = p2 + order * kB;
    vf a0{}, a1{}, a2{}, a3{};
    for (int k = 0; k < order; ++k) {
      a0 += term(p0, k);
      a1 += term(p1, k);
      a2 += term(p2, k);
      a3 += term(p3, k);
    }
    finish_block(b, a0);
    finish_block(b + 1, a1);
    finish_block(b + 2, a2);
    finish_block(b + 3, a3);
  }
  for (; b < n_blocks; ++b) {
    const float* p = blocked + b * order * kB;
    vf acc{};
    for (int k = 0; k < order; ++k) acc += term(p, k);
    finish_block(b, acc);
  }
  float m = FLT_MAX;
  for (int j = 0; j < kB; ++j) m = std::min(m, lane_min[j]);
  return m;
}

// The full pass (all_distances_impl) built per ISA: 8 lanes for x86-64-v4, v3 and plain; 16 for v4 and plain.
float all_distances8(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                     float* block_min) noexcept;
float all_distances16(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                      float* block_min) noexcept;

}  // namespace speechface::models::detail
