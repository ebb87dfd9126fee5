#include "bounded_search.h"

#include "cell_bound.h"
#include "distances.h"
#include "selection.h"

namespace speechface::models::detail {

// Returns the number of keys (<= k; fewer only when fewer distances are finite) in s.heap: sorted
// ascending up to kMaxHeapCandidates, beyond it in no order. *n_started: blocks whose Eq. 5 pass
// began; *n_offered: keys offered to the heap. Real-time safe; cloned like the above.
template <int KB, bool BUFFERED>
SF_INLINE inline int64_t bounded_nearest_impl(const Codebook& cb, const float* w, const float* h, int64_t k,
                                              const BoundedSearch& s, int64_t* n_started, int64_t* n_offered) noexcept {
  using vf = typename Lanes<KB>::F;
  constexpr int kB = KB;
  const int D = cb.search_dims();
  const int64_t n_groups = cb.n_groups();
  const float* blocked = cb.lsf_blocked.data();
  const int32_t* order = cb.search_order.data();
  const vf zero{};
  int64_t n_heap = 0, started = 0, offered = 0;
  // BUFFERED (large k): the keys within the k-th so far are appended to s.heap, and only when
  // kBufferTimes * k of them have gathered are they cut to the k smallest (nth_element), which sets
  // the k-th anew: a few partitions a frame instead of a sift per key.
  const int64_t cap = std::min<int64_t>(kBufferTimes * k, cb.n_blocks() * kB);  // > k: the search selects
  float t_buf = std::numeric_limits<float>::infinity();  // BUFFERED: the k-th at the last cut
  auto cut = [&]() SF_INLINE {
    if (n_heap < k) return;
    if (n_heap > k) k_smallest_keys(s.heap, static_cast<size_t>(n_heap), k, s.hist, s.edge, s.n_edge);
    n_heap = k;
    t_buf = key_distance(s.heap[k - 1]);
  };
  auto kth = [&]() SF_INLINE {
    if constexpr (BUFFERED) return t_buf;
    return n_heap < k ? std::numeric_limits<float>::infinity() : key_distance(s.heap[0]);
  };
  // A finished block: its distances stored, and those within the k-th offered to the heap.
  auto offer = [&](int64_t b, vf d) SF_INLINE {
    std::memcpy(s.distance + b * kB, &d, sizeof d);
    if (!(lane_minimum<KB>(d) <= kth())) return;
    if constexpr (BUFFERED) {  // branch-free: every key written, the count advancing for those within
      const float t = t_buf;
      for (int j = 0; j < kB; ++j) {
        const int32_t cw = order[b * kB + j];
        const float dj = d[j];
        uint32_t bits;
        std::memcpy(&bits, &dj, 4);
        s.heap[n_heap] = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(cw);
        const bool in = (dj <= t) & (cw >= 0);  // NaN and padding never enter
        n_heap += in;
        offered += in;
      }
      if (n_heap >= cap) cut();
      return;
    }
    for (int j = 0; j < kB; ++j) {
      const int32_t cw = order[b * kB + j];
      if (!(d[j] <= kth()) || cw < 0) continue;  // NaN and padding never enter
      const float dj = d[j];  // (no address of a vector's element in clang)
      uint32_t bits;
      std::memcpy(&bits, &dj, 4);
      const uint64_t key = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(cw);
      ++offered;
      if (n_heap < k) {
        s.heap[n_heap++] = key;
        std::push_heap(s.heap, s.heap + n_heap);
      } else if (key < s.heap[0]) {
        replace_top(s.heap, n_heap, key);
      }
    }
  };
  auto term = [&](const float* p, int kk) SF_INLINE { return eq5_term<KB>(p, kk, w, h); };
  // Eq. 5 of blocks list[j] into acc[j], term by term in k order, four blocks at a time (independent chains).
  auto distances = [&](const int32_t* list, int n, vf* acc) SF_INLINE {
    int j = 0;
    for (; j + 4 <= n; j += 4) {
      const float* p0 = blocked + static_cast<int64_t>(list[j]) * D * kB;
      const float* p1 = blocked + static_cast<int64_t>(list[j + 1]) * D * kB;
      const float* p2 = blocked + static_cast<int64_t>(list[j + 2]) * D * kB;
      const float* p3 = blocked + static_cast<int64_t>(list[j + 3]) * D * kB;
      vf a0 = zero, a1 = zero, a2 = zero, a3 = zero;
      for (int kk = 0; kk < D; ++kk) {
        a0 += term(p0, kk);
        a1 += term(p1, kk);
        a2 += term(p2, kk);
        a3 += term(p3, kk);
      }
      acc[j] = a0, acc[j + 1] = a1, acc[j + 2] = a2, acc[j + 3] = a3;
    }
    for (; j < n; ++j) {
      const float* p = blocked + static_cast<int64_t>(list[j]) * D * kB;
      vf a = zero;
      for (int kk = 0; kk < D; ++kk) a += term(p, kk);
      acc[j] = a;
    }
  };
  // kB boxes, transposed (one per lane): their bounds.
  auto box_bound = [&](const float* lo_k, const float* hi_k) SF_INLINE {
    vf acc{};
    for (int kk = 0; kk < D; ++kk) {
      vf lo, hi;
      std::memcpy(&lo, lo_k + kk * kB, sizeof lo);
      std::memcpy(&hi, hi_k + kk * kB, sizeof hi);
      const vf wk = vf{} + w[kk];
      // max(lo - w, w - hi, 0) as max(lo, w) - min(hi, w): the same value, one operation fewer.
      const vf x = (lo > wk ? lo : wk) - (hi < wk ? hi : wk);
      acc += h[kk] * x;
    }
    return acc;
  };

  // The probe, in full. T bounds the k-th nearest (k distinct codewords lie within it): a float at
  // most 2^17 of its bits (1.6 %) above the probe's k-th smallest distance, found from the probe's
  // nearest by growing steps, then bisection on the bits; each step counts the distances within a T,
  // 16 at a time (+inf: fewer than k finite): vector counts, where a histogram of the distances would
  // scatter a count per distance. Its keys within T are collected (branch-free) and the k smallest of
  // them made the heap (buffered: kept). A tight T offers the heap few keys (a T of the k-th smallest
  // block minimum would offer it several times as many).
  {
    using vi = typename Lanes<KB>::I;
    constexpr int kStep = 2 * kB;
    vf acc[kStep];
    const vf nan = zero + std::numeric_limits<float>::quiet_NaN();
    vf near = zero + std::numeric_limits<float>::infinity();  // per lane, the smallest distance
    for (int64_t s0 = 0; s0 < s.n_probe; s0 += kStep) {
      const int n = static_cast<int>(std::min<int64_t>(kStep, s.n_probe - s0));
      distances(s.probe + s0, n, acc);
      for (int j = 0; j < n; ++j) {
        const int64_t b = s.probe[s0 + j];
        vi cw;
        std::memcpy(&cw, order + b * kB, sizeof cw);
        const vf d = cw >= 0 ? acc[j] : nan;  // padding as NaN: never within, never the nearest
        std::memcpy(s.distance + b * kB, &d, sizeof d);
        near = d < near ? d : near;
      }
    }
    // The probe's codewords within t (t = +inf: those finite). One compare a block: a second mask
    // combined with it made GCC build the masks lane by lane.
    auto within = [&](float t) SF_INLINE {
      const vf tv = zero + t;
      vi c{};
      for (int64_t j = 0; j < s.n_probe; ++j) {
        vf d;
        std::memcpy(&d, s.distance + s.probe[j] * kB, sizeof d);
        c -= d <= tv;
      }
      int64_t n = 0;
      for (int l = 0; l < kB; ++l) n += c[l];
      return n;
    };
    float t = std::numeric_limits<float>::infinity();
    const float lo = lane_minimum<KB>(near);
    // (lo < 0: weights not >= 0, a corrupt frame: every finite key is collected.)
    if (s.n_probe * kB >= k && lo >= 0.0f && lo < std::numeric_limits<float>::infinity() && within(t) >= k) {
      auto bits_of = [](float f) { uint32_t u; std::memcpy(&u, &f, 4); return u; };
      auto float_of = [](uint32_t u) { float f; std::memcpy(&f, &u, 4); return f; };
      constexpr uint32_t kTol = 1u << 17, kInfBits = 0x7f800000u;
      if (within(lo) >= k) {
        t = lo;
      } else {
        // within(float_of(below)) < k <= within(float_of(hi)): hi by growing steps, then bisection.
        uint32_t below = bits_of(lo), hi = below;
        for (uint32_t step = 4 * kTol;; step = std::min<uint32_t>(2 * step, 1u << 23)) {  // doubling the value, at most
          below = hi;
          hi = kInfBits - hi > step ? hi + step : kInfBits;  // within(+inf) >= k (checked above)
          if (hi == kInfBits || within(float_of(hi)) >= k) break;
        }
        while (hi - below > kTol) {
          const uint32_t mid = below + (hi - below) / 2;
          if (within(float_of(mid)) >= k) hi = mid; else below = mid;
        }
        t = float_of(hi);
      }
    }
    if (KB == 16 && g_avx512f) {
      n_heap = keys_within16_avx512(s.distance, order, s.probe, s.n_probe, t, s.heap);
    } else {
      for (int64_t j = 0; j < s.n_probe; ++j) {
        const int64_t b = s.probe[j];
        for (int l = 0; l < kB; ++l) {
          const int32_t cw = order[b * kB + l];
          const float d = s.distance[b * kB + l];
          uint32_t bits;
          std::memcpy(&bits, &d, 4);
          s.heap[n_heap] = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(cw);
          n_heap += (d <= t) & (cw >= 0);  // not NaN, not padding
        }
      }
    }
    started += s.n_probe;
    offered += n_heap;
    if constexpr (BUFFERED) {
      t_buf = t;  // k keys or more lie within it
      if (n_heap >= cap) cut();
    } else {
      const int64_t n_keys = n_heap;
      n_heap = std::min(n_heap, k);
      std::make_heap(s.heap, s.heap + n_heap);
      for (int64_t j = n_heap; j < n_keys; ++j)
        if (s.heap[j] < s.heap[0]) replace_top(s.heap, n_heap, s.heap[j]);
    }
  }
  // Every group's box bound; those within the k-th so far, bucketed nearest first.
  for (int64_t sg = 0; sg * kB < n_groups; ++sg) {
    const vf lb = box_bound(cb.group_lo.data() + sg * D * kB, cb.group_hi.data() + sg * D * kB);
    std::memcpy(s.group_lb + sg * kB, &lb, sizeof lb);
  }
  int32_t* in = s.group_order + n_groups;
  int64_t n_in = 0;
  float lo = std::numeric_limits<float>::infinity(), hi = 0.0f;
  {
    const float thr = kth() * kBoundSlack;
    for (int64_t g = 0; g < n_groups; ++g) {
      const float lb = s.group_lb[g];
      in[n_in] = static_cast<int32_t>(g);
      const bool keep = lb <= thr;
      n_in += keep;
      if (keep) lo = std::min(lo, lb), hi = std::max(hi, lb);
    }
  }
  uint32_t count[kGroupBuckets + 1] = {};
  const float scale = hi > lo ? (kGroupBuckets - 1) / (hi - lo) : 0.0f;
  auto bucket = [&](int32_t g) SF_INLINE {
    const float f = (s.group_lb[g] - lo) * scale;  // >= 0; NaN (infinite bounds): the last bucket
    return f < kGroupBuckets - 1 ? static_cast<int>(f) : kGroupBuckets - 1;
  };
  for (int64_t i = 0; i < n_in; ++i) ++count[bucket(in[i]) + 1];
  for (int i = 1; i <= kGroupBuckets; ++i) count[i] += count[i - 1];
  for (int64_t i = 0; i < n_in; ++i) s.group_order[count[bucket(in[i])]++] = in[i];

  // The groups in that order; in each, the blocks whose cell bound (cell_bound.h: their box's, then
  // some codeword's) is within the k-th. Their distances run a batch of blocks at a time (enough for
  // independent chains).
  constexpr int kBatch = 4 * kB;
  int32_t list[kBatch + kB];
  vf acc[kBatch + kB];
  int n = 0;
  auto run_batch = [&]() SF_INLINE {
    started += n;
    distances(list, n, acc);
    for (int j = 0; j < n; ++j) offer(list[j], acc[j]);
    n = 0;
  };
  for (int64_t i = 0; i < n_in; ++i) {
    const int64_t g = s.group_order[i];
    const float thr = kth() * kBoundSlack;
    if (!(s.group_lb[g] <= thr)) continue;
    unsigned probed = s.probe_mark[static_cast<size_t>(g) * (KB / 8)];  // the group's blocks' bits
    if constexpr (KB == 16) probed |= static_cast<unsigned>(s.probe_mark[static_cast<size_t>(g) * 2 + 1]) << 8;
    int boxed = 0;
    n += cell_filter(cb, g, *s.cells, s.cells->threshold(thr), probed, list + n, &boxed);
    if (n >= kBatch) run_batch();
  }
  run_batch();
  if constexpr (BUFFERED) {
    cut();  // the k nearest, in no order
  } else {
    std::sort_heap(s.heap, s.heap + n_heap);
  }
  *n_started = started;
  *n_offered = offered;
  return n_heap;
}
SF_SIMD_CLONES
int64_t bounded_nearest8(const Codebook& cb, const float* w, const float* h, int64_t k, const BoundedSearch& s,
                         int64_t* n_started, int64_t* n_offered) noexcept {
  return k > kMaxHeapCandidates ? bounded_nearest_impl<8, true>(cb, w, h, k, s, n_started, n_offered)
                                 : bounded_nearest_impl<8, false>(cb, w, h, k, s, n_started, n_offered);
}
SF_SIMD_CLONES16
int64_t bounded_nearest16(const Codebook& cb, const float* w, const float* h, int64_t k, const BoundedSearch& s,
                          int64_t* n_started, int64_t* n_offered) noexcept {
  return k > kMaxHeapCandidates ? bounded_nearest_impl<16, true>(cb, w, h, k, s, n_started, n_offered)
                                 : bounded_nearest_impl<16, false>(cb, w, h, k, s, n_started, n_offered);
}

}  // namespace speechface::models::detail
