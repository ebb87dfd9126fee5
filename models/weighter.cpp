#include "weighter.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "cell_bound.h"
#include "dsp/analysis.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#define SF_COMPRESS_X86 1
#endif

namespace speechface::models {
namespace {
// GCC: one build for x86-64-v4 (AVX-512: the same 8-lane vectors, with 32 registers and masked
// compares; 0.95x the CPU time of synth on Zen 5, and the same bits as v3, both fusing with FMA), one
// for x86-64-v3 (AVX2 + FMA), one for plain x86-64, picked at load time by what the CPU supports.
// Other compilers (clang for the fuzz build) and ThreadSanitizer builds (TSan cannot run an ifunc
// resolver before it is initialised): the plain one.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__)
#define SF_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#define SF_SIMD_CLONES16 __attribute__((target_clones("arch=x86-64-v4", "default")))
// The same builds with contraction off: loops whose bits must be the plain build's (the softmax's).
#define SF_EXACT_CLONES \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"), optimize("fp-contract=off")))
#else
#define SF_SIMD_CLONES
#define SF_SIMD_CLONES16
#define SF_EXACT_CLONES
#endif
// On a lambda inside a cloned function: a lambda not inlined is built once, for plain x86-64 (no FMA:
// other bits than the clone's, and slower).
#define SF_INLINE __attribute__((always_inline))
constexpr int64_t kChunk = 256;  // candidates per gamma-search chunk
constexpr size_t kEdgeKeys = 4096;  // selection scratch: keys of the histogram bin holding the k-th
constexpr int kMaxBoundedCandidates = 256;  // bounded search: up to this max_candidates
constexpr int64_t kMaxHeapCandidates = 64;  // its k nearest so far in a heap up to this; beyond, buffered
constexpr int64_t kBufferTimes = 4;  // buffered: keys gathered, in multiples of k, before a cut
constexpr size_t kHistBins = 1024;  // selection histogram bins
constexpr size_t kFewKeys = 256;  // selection: this few collected keys are partitioned directly

// One SIMD value of KB floats / ints, one codeword per lane (GCC vector extensions). KB = 8 (the
// Codebook's block of 8): one AVX register in the v3 and v4 clones, two SSE registers in the default
// one. KB = 16 (blocks of 16, chosen where the CPU has AVX-512): one AVX-512 register.
template <int KB>
struct Lanes {
  typedef float F __attribute__((vector_size(4 * KB)));
  typedef int32_t I __attribute__((vector_size(4 * KB)));
};

// Selection keys: (distance bits << 32 | codeword). Non-negative floats order as their bits, so integer
// order is (distance, index) order.
inline float key_distance(uint64_t key) noexcept {
  const uint32_t bits = static_cast<uint32_t>(key >> 32);
  float d;
  std::memcpy(&d, &bits, 4);
  return d;
}
// Selection histograms of non-negative distances: a bin is the top 16 bits of the float (8 of
// exponent, 7 of mantissa: 0.8 % wide) counted from lo_top (the smallest's top bits); the last bin,
// kHistBins - 1, is open-ended (and takes NaN).
SF_INLINE inline uint32_t hist_top(float v) noexcept {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  return bits >> 16;
}
SF_INLINE inline uint32_t hist_bin(float v, uint32_t lo_top) noexcept {
  return std::min(hist_top(v) - lo_top, static_cast<uint32_t>(kHistBins) - 1);
}
// The bin of kHistBins holding the k-th smallest counted value (the first whose running count reaches
// k; the last bin if none before it does); *below: the count before it. Sixteen bins at a time (a sum
// GCC vectorises), then one at a time.
uint32_t kth_bin(const uint32_t* hist, int64_t k, int64_t* below) noexcept {
  const uint32_t last = static_cast<uint32_t>(kHistBins) - 1;
  int64_t seen = 0;
  uint32_t bin = 0;
  for (; bin + 16 <= last; bin += 16) {
    uint32_t sum = 0;
    for (int j = 0; j < 16; ++j) sum += hist[bin + j];
    if (seen + sum >= k) break;
    seen += sum;
  }
  while (bin < last && seen + hist[bin] < k) seen += hist[bin++];
  *below = seen;
  return bin;
}
// The upper edge (the largest float) of the bin holding the k-th smallest counted value: >= it. +inf
// when that is the open-ended last bin.
float kth_bin_edge(const uint32_t* hist, uint32_t lo_top, int64_t k) noexcept {
  int64_t below = 0;
  const uint32_t bin = kth_bin(hist, k, &below);
  if (bin == static_cast<uint32_t>(kHistBins) - 1) return std::numeric_limits<float>::infinity();
  const uint32_t edge = ((lo_top + bin + 1) << 16) - 1;
  float t;
  std::memcpy(&t, &edge, 4);
  return t;
}
// k_smallest_keys' split: the keys of bins < bin (bin = (distance bits - lo_bits) >> shift) moved to
// the front of keys, in place and in order, and those of bin appended at edge; returns their count.
// Branch-free, a key at a time.
size_t split_keys(uint64_t* keys, size_t n, uint32_t lo_bits, int shift, uint32_t bin, uint64_t* edge) noexcept {
  size_t n_front = 0, n_edge = 0;
  for (size_t j = 0; j < n; ++j) {
    const uint64_t key = keys[j];
    const uint32_t kb = (static_cast<uint32_t>(key >> 32) - lo_bits) >> shift;
    keys[n_front] = key;
    n_front += kb < bin;
    edge[n_edge] = key;
    n_edge += kb == bin;
  }
  return n_edge;
}
#ifdef SF_COMPRESS_X86
const bool g_avx512f = [] {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f");
}();
// The same, 8 keys at a time: each side compressed in a register and stored under a mask of its count
// (a compress straight to memory is microcoded on AMD's Zen 4; maskz shifts: GCC 12 warns of the plain
// forms' undefined source). The front's store never passes the keys already read.
__attribute__((target("avx512f,popcnt"))) size_t split_keys_avx512(uint64_t* keys, size_t n, uint32_t lo_bits, int shift,
                                                           uint32_t bin, uint64_t* edge) noexcept {
  const __m512i lo = _mm512_set1_epi64(lo_bits), b = _mm512_set1_epi64(bin);
  const __m128i sh = _mm_cvtsi32_si128(shift);
  size_t n_front = 0, n_edge = 0;
  for (size_t j = 0; j < n; j += 8) {
    const __mmask8 valid = static_cast<__mmask8>(n - j >= 8 ? 0xffu : (1u << (n - j)) - 1);
    const __m512i key = _mm512_maskz_loadu_epi64(valid, keys + j);
    const __m512i kb = _mm512_maskz_srl_epi64(0xff, _mm512_sub_epi64(_mm512_maskz_srli_epi64(0xff, key, 32), lo), sh);
    const __mmask8 front = _mm512_mask_cmplt_epu64_mask(valid, kb, b), at = _mm512_mask_cmpeq_epu64_mask(valid, kb, b);
    const int n_f = __builtin_popcount(front), n_a = __builtin_popcount(at);
    _mm512_mask_storeu_epi64(keys + n_front, static_cast<__mmask8>((1u << n_f) - 1), _mm512_maskz_compress_epi64(front, key));
    _mm512_mask_storeu_epi64(edge + n_edge, static_cast<__mmask8>((1u << n_a) - 1), _mm512_maskz_compress_epi64(at, key));
    n_front += n_f;
    n_edge += n_a;
  }
  return n_edge;
}
#else
constexpr bool g_avx512f = false;
inline size_t split_keys_avx512(uint64_t*, size_t, uint32_t, int, uint32_t, uint64_t*) noexcept { return 0; }
#endif
// keys[0, k) made the k smallest of keys[0, n) (0 < k < n; in no order). Few keys: partitioned
// directly. More: a histogram of their distances' bits (kHistBins bins spanning [smallest, largest])
// finds the bin holding the k-th; keys below it are in, keys above it out, and only that bin's few
// are partitioned in edge (room for n_edge keys; a bin too crowded for it: everything is). hist:
// kHistBins counters.
SF_SIMD_CLONES
void k_smallest_keys(uint64_t* keys, size_t n, int64_t k, uint32_t* hist, uint64_t* edge, size_t n_edge_room) noexcept {
  if (n <= kFewKeys) {
    std::nth_element(keys, keys + (k - 1), keys + n);
    return;
  }
  uint32_t lo_bits = UINT32_MAX, hi_bits = 0;
  for (size_t j = 0; j < n; ++j) {
    const auto bits = static_cast<uint32_t>(keys[j] >> 32);
    lo_bits = std::min(lo_bits, bits);
    hi_bits = std::max(hi_bits, bits);
  }
  int shift = 0;
  while (((hi_bits - lo_bits) >> shift) >= kHistBins) ++shift;
  std::fill_n(hist, kHistBins, 0u);
  for (size_t j = 0; j < n; ++j) ++hist[(static_cast<uint32_t>(keys[j] >> 32) - lo_bits) >> shift];
  int64_t below = 0;
  const uint32_t bin = kth_bin(hist, k, &below);  // every key is counted (n >= k): the k-th's bin
  if (hist[bin] >= n_edge_room) {  // (the split below writes one past the bin's keys) mass ties: everything
    std::nth_element(keys, keys + (k - 1), keys + n);
    return;
  }
  // Split: keys in bins < bin to the front (in place), that bin's keys aside.
  const size_t n_edge = g_avx512f ? split_keys_avx512(keys, n, lo_bits, shift, bin, edge)
                                  : split_keys(keys, n, lo_bits, shift, bin, edge);
  std::nth_element(edge, edge + (k - below - 1), edge + n_edge);
  std::copy(edge, edge + (k - below), keys + below);
}

// The k keys as candidates: codeword indices and distances - d_min.
void keys_to_candidates(const uint64_t* keys, int64_t k, float d_min, int32_t* cand, double* cand_d) noexcept {
  for (int64_t c = 0; c < k; ++c) {
    cand[c] = static_cast<int32_t>(keys[c] & 0xffffffffu);
    cand_d[c] = static_cast<double>(key_distance(keys[c])) - d_min;
  }
}

// keys[0, k) in codeword order (their low 32 bits; distinct, below 64 n_words): the order the softmax
// sums a large selection in, the same whichever search found it (a sort by distance costs more).
// tmp: room for k keys. With n_words <= 4 k (bits: n_words words, base: n_words counters): each key
// stored at its rank, the number of codewords set below its own in a bitmap of the k (2.3x faster
// than the radix sort for 256 of 16k codewords, 1.5x of 64k, standalone). Else an LSD radix sort, a
// byte a pass, as many passes as the largest index has bytes.
SF_SIMD_CLONES
void sort_by_codeword(uint64_t* keys, int64_t k, uint64_t* tmp, uint64_t* bits, uint32_t* base, size_t n_words) noexcept {
  if (n_words > 0 && n_words <= 4 * static_cast<size_t>(k)) {
    std::fill_n(bits, n_words, uint64_t{0});
    for (int64_t c = 0; c < k; ++c) {
      const auto cw = static_cast<uint32_t>(keys[c]);
      bits[cw >> 6] |= uint64_t{1} << (cw & 63);
    }
    uint32_t run = 0;
    for (size_t w = 0; w < n_words; ++w) {
      base[w] = run;
      run += static_cast<uint32_t>(__builtin_popcountll(bits[w]));
    }
    for (int64_t c = 0; c < k; ++c) {
      const auto cw = static_cast<uint32_t>(keys[c]);
      const uint64_t below = bits[cw >> 6] & ((uint64_t{1} << (cw & 63)) - 1);
      tmp[base[cw >> 6] + static_cast<uint32_t>(__builtin_popcountll(below))] = keys[c];
    }
    std::copy(tmp, tmp + k, keys);
    return;
  }
  uint32_t top = 0;
  for (int64_t c = 0; c < k; ++c) top |= static_cast<uint32_t>(keys[c]);
  int n_pass = 0;
  while (n_pass < 4 && (top >> (8 * n_pass)) != 0) ++n_pass;
  // Every pass's counts in one read of the keys; the passes then go back and forth between keys and tmp.
  uint32_t count[4][257];
  for (int p = 0; p < n_pass; ++p) std::fill_n(count[p], 257, 0u);
  for (int64_t c = 0; c < k; ++c)
    for (int p = 0; p < n_pass; ++p) ++count[p][((keys[c] >> (8 * p)) & 0xff) + 1];
  uint64_t* from = keys;
  uint64_t* to = tmp;
  for (int p = 0; p < n_pass; ++p) {
    uint32_t* at = count[p];
    for (int d = 1; d <= 256; ++d) at[d] += at[d - 1];
    for (int64_t c = 0; c < k; ++c) to[at[(from[c] >> (8 * p)) & 0xff]++] = from[c];
    std::swap(from, to);
  }
  if (from != keys) std::copy(from, from + k, keys);
}

// The probe's keys within t, blocks of 16 (their padding's distances NaN: never within), appended
// at keys in block and lane order: AVX-512's compress (in a register, stored under a mask, as in
// split_keys_avx512) where the CPU has it (blocks of 16 are chosen only there; a test may build them
// anywhere), else a branch-free loop. Returns the count.
#ifdef SF_COMPRESS_X86
__attribute__((target("avx512f,popcnt"))) int64_t keys_within16_avx512(const float* distance, const int32_t* order,
                                                                 const int32_t* blocks, int64_t n_blocks, float t,
                                                                 uint64_t* keys) noexcept {
  const __m512 tv = _mm512_set1_ps(t);
  int64_t n = 0;
  for (int64_t j = 0; j < n_blocks; ++j) {
    const int64_t at = static_cast<int64_t>(blocks[j]) * 16;
    const __m512 d = _mm512_loadu_ps(distance + at);
    const __mmask16 in = _mm512_cmp_ps_mask(d, tv, _CMP_LE_OQ);  // NaN: out
    // bits << 32 | codeword, 8 lanes at a time (maskz: GCC 12 warns of the plain forms' undefined source)
    auto key = [&](int half) __attribute__((target("avx512f,popcnt"))) {
      const __m256i b8 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(distance + at + 8 * half));
      const __m256i c8 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(order + at + 8 * half));
      return _mm512_or_si512(_mm512_maskz_slli_epi64(0xff, _mm512_maskz_cvtepu32_epi64(0xff, b8), 32),
                             _mm512_maskz_cvtepu32_epi64(0xff, c8));
    };
    const __m512i k0 = key(0), k1 = key(1);
    const __mmask8 in0 = static_cast<__mmask8>(in), in1 = static_cast<__mmask8>(in >> 8);
    const int n0 = __builtin_popcount(in0), n1 = __builtin_popcount(in1);
    _mm512_mask_storeu_epi64(keys + n, static_cast<__mmask8>((1u << n0) - 1), _mm512_maskz_compress_epi64(in0, k0));
    n += n0;
    _mm512_mask_storeu_epi64(keys + n, static_cast<__mmask8>((1u << n1) - 1), _mm512_maskz_compress_epi64(in1, k1));
    n += n1;
  }
  return n;
}
#else
inline int64_t keys_within16_avx512(const float*, const int32_t*, const int32_t*, int64_t, float, uint64_t*) noexcept { return 0; }
#endif

// The max-heap heap[0, n) with its top replaced by a smaller key: one sift down (keys are distinct).
inline void replace_top(uint64_t* heap, int64_t n, uint64_t key) noexcept {
  int64_t i = 0;
  for (int64_t c = 1; c < n; c = 2 * i + 1) {
    c += c + 1 < n && heap[c + 1] > heap[c];
    if (heap[c] < key) break;
    heap[i] = heap[c];
    i = c;
  }
  heap[i] = key;
}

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
  // Four blocks at a time: four independent accumulation chains hide the add latency (eight
  // measured no faster).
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
SF_SIMD_CLONES
float all_distances8(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                     float* block_min) noexcept {
  return all_distances_impl<8>(blocked, n_blocks, order, w, h, d, block_min);
}
SF_SIMD_CLONES16
float all_distances16(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h, float* d,
                      float* block_min) noexcept {
  return all_distances_impl<16>(blocked, n_blocks, order, w, h, d, block_min);
}

// The bounded search (up to kMaxBoundedCandidates): the k nearest codewords by (distance, index),
// exactly, computing Eq. 5 in full for few of them. Lower bounds:
// - For a box [lo, hi] holding codeword values L, every term h_k max(lo_k - w_k, w_k - hi_k, 0) is
//   <= h_k |w_k - L_k|, so a box's bound is <= the Eq. 5 distance of every codeword in it (within
//   float rounding, which the slack kBoundSlack covers).
// - The cell bound (cell_bound.h): the same on 8-bit cells of each dimension, of a block's box and of
//   each codeword, in integers.
// The search keeps the k best (distance, index) keys found so far in a max-heap (up to
// kMaxHeapCandidates; beyond, BUFFERED: every key within the k-th so far appended, cut to the k best
// when kBufferTimes * k have gathered); the k-th of them bounds what is still wanted. First the
// probe's blocks (those holding the previous frame's nearest, and up to kMaxHeapCandidates their
// successors: speech moves on, and k-d neighbours are alike) in full, then the groups of
// kBlock blocks nearest first (bucketed by their box bound), and in each group the blocks whose cell
// bound (of the box, then of some codeword) is within the k-th, in full: Eq. 5's sum in its order, the
// full pass's bits. Nothing within the k-th is dropped, so the heap (buffer) ends with the k a full
// sort would give.
constexpr float kBoundSlack = 1.0f + 2e-4f;
constexpr int kGroupBuckets = 64;

struct BoundedSearch {
  const int32_t* probe;      // blocks searched first, in full (marked in probe_mark)
  int64_t n_probe;
  const uint8_t* probe_mark;  // a bit per block
  uint64_t* heap;             // (distance bits << 32 | codeword) keys; room for the probe's 8 per block
  float* group_lb;            // per group (padded to kBlock), and first the probe's block minima
  int32_t* group_order;       // 2 x n_groups
  float* distance;            // per position: the distances finished in full
  const CellQuery* cells;     // the frame's side of the cell bound
  uint32_t* hist;             // kHistBins (large k: the probe's threshold, and the cuts)
  uint64_t* edge;             // n_edge keys (large k: the cuts' scratch)
  size_t n_edge;
};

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
  // 16 at a time (+inf: fewer than k finite). 12 counts a frame at K = 20 (the 10-minute file). Its
  // keys within T are collected (branch-free) and the k smallest of them made the heap (buffered:
  // kept). At K = 20 the heap is offered 45 keys a frame in all (bench_kernels' mean_collected, 16k
  // codewords), where T = the k-th smallest block minimum let in 231. A histogram of the distances
  // (a bin of 0.8 %) took a scattered count per distance: BM_WeighterDefault/16384/20 min 15.05 us
  // against 14.62 here, BM_WeighterOptimised 39.88 against 39.47 (5 interleaved rounds of 10).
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

// For each of n_g gammas: out[g][k] += sum_c v[g][c] L[cand[c]][k], wsum[g] += sum_c v[g][c], over m
// candidates (v rows of stride v_stride; L: the codebook's rows of `order` LSFs, read as floats and
// widened, exactly: a copy of the rows as doubles, or a gather from the blocked layout, cost more
// than these sums at K = 256). Order 20 (the default): the sums held in registers (measured 20 %
// faster); a fixed order of 16 measured slower than the generic loop, so other orders use the
// generic loop. Real-time safe; cloned like the above.
// G gammas at a time (5, as the default grid's 10 divide): each gamma's sums in candidate order as
// alone (the same bits), G independent chains (one gamma's are as long as the candidates:
// latency-bound at K = 256; 5 instead of 2: their share of BM_WeighterOptimised fell from 12 % to 9 %).
template <int ORDER, int G>
SF_INLINE inline void weighted_sums_gammas(const double* v, int64_t v_stride, int64_t m, const float* L, const int32_t* cand,
                                           double* out, double* wsum) noexcept {
  static_assert(G >= 1 && G <= 5);
  double acc[G][ORDER] = {};
  // The weight sums as scalars: as an array (or a vector built lane by lane) GCC kept them in memory,
  // a store in the chain.
  double ws0 = 0.0, ws1 = 0.0, ws2 = 0.0, ws3 = 0.0, ws4 = 0.0;
  for (int64_t c = 0; c < m; ++c) {
    const float* lc = L + static_cast<int64_t>(cand[c]) * ORDER;
    auto gamma = [&](int g, double& ws) SF_INLINE {
      const double x = v[g * v_stride + c];
      ws += x;
      for (int k = 0; k < ORDER; ++k) acc[g][k] += x * static_cast<double>(lc[k]);
    };
    gamma(0, ws0);
    if constexpr (G > 1) gamma(1, ws1);
    if constexpr (G > 2) gamma(2, ws2);
    if constexpr (G > 3) gamma(3, ws3);
    if constexpr (G > 4) gamma(4, ws4);
  }
  for (int g = 0; g < G; ++g)
    for (int k = 0; k < ORDER; ++k) out[g * ORDER + k] += acc[g][k];
  const double ws[5] = {ws0, ws1, ws2, ws3, ws4};
  for (int g = 0; g < G; ++g) wsum[g] += ws[g];
}
template <int ORDER>
SF_INLINE inline void weighted_sums_fixed(const double* v, int n_g, int64_t v_stride, int64_t m, const float* L,
                                          const int32_t* cand, double* out, double* wsum) noexcept {
  int g = 0;
  for (; g + 5 <= n_g; g += 5)
    weighted_sums_gammas<ORDER, 5>(v + g * v_stride, v_stride, m, L, cand, out + g * ORDER, wsum + g);
  for (; g + 2 <= n_g; g += 2)
    weighted_sums_gammas<ORDER, 2>(v + g * v_stride, v_stride, m, L, cand, out + g * ORDER, wsum + g);
  for (; g < n_g; ++g) weighted_sums_gammas<ORDER, 1>(v + g * v_stride, v_stride, m, L, cand, out + g * ORDER, wsum + g);
}

SF_SIMD_CLONES
void weighted_sums(const double* v, int n_g, int64_t v_stride, int64_t m, const float* L, const int32_t* cand, int order,
                   double* out, double* wsum) noexcept {
  if (order == 20) return weighted_sums_fixed<20>(v, n_g, v_stride, m, L, cand, out, wsum);
  for (int64_t c = 0; c < m; ++c) {
    const float* lc = L + static_cast<int64_t>(cand[c]) * order;
    for (int g = 0; g < n_g; ++g) {
      const double vg = v[g * v_stride + c];
      double* o = out + g * order;
      for (int k = 0; k < order; ++k) o[k] += vg * static_cast<double>(lc[k]);
      wsum[g] += vg;
    }
  }
}

// Eq. 6's numerators of m candidates (distances dd, shifted by d_min) for each of n_g gammas into
// v[g * kChunk + c]: run[c] (v at this gamma), 0 past the pruning bound; run advanced by step. Products
// and compares only, unfused (contraction off): every build gives the plain build's bits.
SF_EXACT_CLONES
void numerators(const double* dd, int64_t m, const double* gammas, int n_g, double prune, double* run,
                const double* step, double* v) noexcept {
  for (int g = 0; g < n_g; ++g) {
    double* vg = v + g * kChunk;
    const double gamma = gammas[g];
    for (int64_t c = 0; c < m; ++c) {
      vg[c] = gamma * dd[c] > prune ? 0.0 : run[c];
      run[c] *= step[c];
    }
  }
}

// Eq. 8's sums: pcs[k] += v[c] F[cand[c]][k] over the n candidates in order, W PCs at a time held in
// registers (pcs[] in memory beside v[] kept them there, each add waiting on a store). Unfused
// (contraction off): every build gives the plain build's bits.
template <int W>
SF_INLINE inline void pc_block(const double* v, const int32_t* cand, int64_t n, const float* F, int n_pcs, double* pcs) noexcept {
  double acc[W];
  for (int j = 0; j < W; ++j) acc[j] = pcs[j];
  for (int64_t c = 0; c < n; ++c) {
    const double vc = v[c];
    const float* fi = F + static_cast<int64_t>(cand[c]) * n_pcs;
    for (int j = 0; j < W; ++j) acc[j] += vc * fi[j];
  }
  for (int j = 0; j < W; ++j) pcs[j] = acc[j];
}
SF_EXACT_CLONES
void pc_sums(const double* v, const int32_t* cand, int64_t n, const float* F, int n_pcs, double* pcs) noexcept {
  int k = 0;
  for (; k + 8 <= n_pcs; k += 8) pc_block<8>(v, cand, n, F + k, n_pcs, pcs + k);
  if (k + 4 <= n_pcs) pc_block<4>(v, cand, n, F + k, n_pcs, pcs + k), k += 4;
  if (k + 2 <= n_pcs) pc_block<2>(v, cand, n, F + k, n_pcs, pcs + k), k += 2;
  if (k < n_pcs) pc_block<1>(v, cand, n, F + k, n_pcs, pcs + k);
}

std::vector<double> gamma_grid(const WeighterConfig& c) {
  if (!(c.gamma_min > 0.0) || c.gamma_max < c.gamma_min || !(c.gamma_step > 0.0))
    throw std::invalid_argument("weighter: gamma grid must satisfy 0 < min <= max, step > 0");
  std::vector<double> g;
  for (int i = 0; c.gamma_min + i * c.gamma_step <= c.gamma_max + 1e-9; ++i) g.push_back(c.gamma_min + i * c.gamma_step);
  return g;
}
}  // namespace

int Codebook::preferred_block() {
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__)
  // Blocks of 16 fill an AVX-512 register: synth's CPU time 0.89x that of blocks of 8 on Zen 5 (min
  // of 15, interleaved), though their looser boxes start Eq. 5 on 28 % of the blocks instead of 20 %.
  // Without AVX-512 a block of 16 is two registers and ran 6x slower (GCC's lowering), so 8; and
  // without VNNI (the first AVX-512 CPUs) its cell bound has no SIMD kernel, so 8 there too.
  if (dsp::cpu_runs_x86_64_v4() && has_simd_cell_kernel(16)) return 16;
#endif
  return 8;
}

std::vector<int32_t> Codebook::kd_order() const {
  if (lsf_order < 1 || lsf_order > dsp::kMaxLpcOrder)  // a frame's arrays hold kMaxLpcOrder + 1 dimensions
    throw std::invalid_argument("codebook: " + std::to_string(lsf_order) + " LSFs, not 1 to " +
                                std::to_string(dsp::kMaxLpcOrder));
  const int64_t n = n_codewords();
  const int D = search_dims();
  auto value = [&](int64_t i, int k) { return k < lsf_order ? lsf_rad[i * lsf_order + k] : energy[i]; };
  // Spread is weighed by typical Eq. 5 weights: the codewords' own (they are frames of speech), the
  // energy dimension at beta 0.25.
  std::vector<double> typical(D, 0.0), lsf(lsf_order), h(lsf_order);
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < lsf_order; ++k) lsf[k] = lsf_rad[i * lsf_order + k];
    dsp::lsf_weights(lsf.data(), lsf_order, h.data());
    double h_mean = 0.0;
    for (int k = 0; k < lsf_order; ++k) {
      typical[k] += h[k];
      h_mean += h[k] / lsf_order;
    }
    if (D > lsf_order) typical[lsf_order] += 0.25 * h_mean;
  }
  std::vector<int32_t> order(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) order[i] = static_cast<int32_t>(i);
  // Halve [lo, hi) (lo a multiple of 16) at a multiple of 16 positions, or of 8 once it holds 16 or
  // fewer, down to eight, across the principal axis of its codewords in the weighted space (value_k
  // typical_k): LSFs are strongly correlated, and halves across their main direction are compact in
  // every dimension, so that blocks hold fewer far codewords than halving one dimension gives (the
  // bounded search computes Eq. 5 for about 10 % fewer blocks). The axis: power iterations, from the
  // dimension of widest spread, on the covariance of a strided sample of the node. A value not finite
  // or beyond kMaxAbsCoord (a corrupt codeword) takes no part and orders its codeword last. Ties
  // broken by index: deterministic (a plain build: no fused arithmetic to differ between CPUs).
  constexpr double kMaxAbsCoord = 1.0e3;
  constexpr int kPowerSteps = 16, kDims = dsp::kMaxLpcOrder + 1;
  constexpr int64_t kAxisSample = 256;
  std::vector<double> x(static_cast<size_t>(n) * D);
  std::vector<uint8_t> sane(static_cast<size_t>(n), 1);
  for (int64_t i = 0; i < n; ++i)
    for (int k = 0; k < D; ++k) {
      const double v = value(i, k);
      const bool ok = std::isfinite(v) && std::fabs(v) <= kMaxAbsCoord;
      x[static_cast<size_t>(i * D + k)] = ok ? v * typical[k] : 0.0;
      sane[static_cast<size_t>(i)] &= ok;
    }
  std::vector<double> key(static_cast<size_t>(n));
  std::vector<std::pair<int64_t, int64_t>> todo{{0, n}};
  while (!todo.empty()) {
    const auto [lo, hi] = todo.back();
    todo.pop_back();
    if (hi - lo <= 8) continue;
    const int64_t unit = hi - lo > 16 ? 16 : 8;
    const int64_t stride = std::max<int64_t>(1, (hi - lo) / kAxisSample);
    double mean[kDims] = {}, cov[kDims * kDims] = {};
    int64_t count = 0;
    for (int64_t p = lo; p < hi; p += stride) {
      const int32_t i = order[p];
      if (!sane[i]) continue;
      ++count;
      for (int k = 0; k < D; ++k) mean[k] += x[static_cast<size_t>(i) * D + k];
    }
    for (int k = 0; k < D; ++k) mean[k] = count ? mean[k] / count : 0.0;
    for (int64_t p = lo; p < hi; p += stride) {
      const int32_t i = order[p];
      if (!sane[i]) continue;
      double c[kDims];
      for (int k = 0; k < D; ++k) c[k] = x[static_cast<size_t>(i) * D + k] - mean[k];
      for (int k = 0; k < D; ++k)
        for (int l = 0; l <= k; ++l) cov[k * kDims + l] += c[k] * c[l];
    }
    for (int k = 0; k < D; ++k)
      for (int l = 0; l < k; ++l) cov[l * kDims + k] = cov[k * kDims + l];
    double axis[kDims] = {};
    int widest = 0;
    for (int k = 1; k < D; ++k) widest = cov[k * kDims + k] > cov[widest * kDims + widest] ? k : widest;
    axis[widest] = 1.0;
    for (int step = 0; step < kPowerSteps; ++step) {  // axis <- C axis, normalised
      double next[kDims] = {}, norm = 0.0;
      for (int k = 0; k < D; ++k) {
        for (int l = 0; l < D; ++l) next[k] += cov[k * kDims + l] * axis[l];
        norm += next[k] * next[k];
      }
      if (!(norm > 0.0) || !std::isfinite(norm)) break;  // all alike: keep the axis
      norm = std::sqrt(norm);
      for (int k = 0; k < D; ++k) axis[k] = next[k] / norm;
    }
    for (int64_t p = lo; p < hi; ++p) {
      const int32_t i = order[p];
      double dot = 0.0;
      for (int k = 0; k < D; ++k) dot += x[static_cast<size_t>(i) * D + k] * axis[k];
      key[static_cast<size_t>(i)] = sane[i] ? dot : std::numeric_limits<double>::infinity();
    }
    const int64_t mid = lo + ((hi - lo + unit - 1) / unit / 2) * unit;
    std::nth_element(order.begin() + lo, order.begin() + mid, order.begin() + hi,
                     [&](int32_t a, int32_t b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    todo.push_back({lo, mid});
    todo.push_back({mid, hi});
  }
  return order;
}

void Codebook::build_search_layout(const std::vector<int32_t>& order, int block_codewords) {
  if (block_codewords == 0) block_codewords = preferred_block();
  if (block_codewords != 8 && block_codewords != 16)
    throw std::invalid_argument("codebook: search blocks of 8 or 16 codewords, not " + std::to_string(block_codewords));
  if (lsf_order < 1 || lsf_order > dsp::kMaxLpcOrder)  // a frame's arrays hold kMaxLpcOrder + 1 dimensions
    throw std::invalid_argument("codebook: " + std::to_string(lsf_order) + " LSFs, not 1 to " +
                                std::to_string(dsp::kMaxLpcOrder));
  const int64_t n = n_codewords();
  if (static_cast<int64_t>(order.size()) != n)
    throw std::invalid_argument("codebook: a search order of " + std::to_string(order.size()) + " codewords for " +
                                std::to_string(n));
  std::vector<uint8_t> seen(static_cast<size_t>(n), 0);
  for (int32_t i : order) {
    if (i < 0 || i >= n || seen[static_cast<size_t>(i)])
      throw std::invalid_argument("codebook: the search order is not a permutation of the codewords (entry " +
                                  std::to_string(i) + ")");
    seen[static_cast<size_t>(i)] = 1;
  }
  block = block_codewords;
  const int B = block;
  const int64_t nb = n_blocks(), ng = n_groups();
  const int D = search_dims();
  const int64_t n_supers = (ng + B - 1) / B;
  auto value = [&](int64_t i, int k) { return k < lsf_order ? lsf_rad[i * lsf_order + k] : energy[i]; };
  search_order.assign(static_cast<size_t>(nb * B), -1);
  std::copy(order.begin(), order.end(), search_order.begin());
  search_pos.assign(static_cast<size_t>(n), 0);
  for (int64_t p = 0; p < n; ++p) search_pos[search_order[p]] = static_cast<int32_t>(p);

  lsf_blocked.assign(static_cast<size_t>(nb * B * D), kPadLsfRad);
  group_lo.assign(static_cast<size_t>(n_supers * D * B), kPadLsfRad);
  group_hi.assign(group_lo.size(), kPadLsfRad);
  for (int64_t b = 0; b < nb; ++b) {
    const int64_t g = b / B, jb = b % B;
    for (int k = 0; k < D; ++k) {
      float lo = FLT_MAX, hi = -FLT_MAX;
      for (int64_t p = b * B; p < std::min(n, (b + 1) * B); ++p) {
        const float v = value(search_order[p], k);
        lsf_blocked[static_cast<size_t>((b * D + k) * B + p % B)] = v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      float& glo = group_lo[static_cast<size_t>(((g / B) * D + k) * B + g % B)];
      float& ghi = group_hi[static_cast<size_t>(((g / B) * D + k) * B + g % B)];
      glo = jb == 0 ? lo : std::min(glo, lo);
      ghi = jb == 0 ? hi : std::max(ghi, hi);
    }
  }
  build_cell_codes(*this);
}

// Every member at once, each with the size this codebook and config need, to f(vector, size).
template <class Scratch, class F>
void WeighterScratch::for_each(Scratch& s, const Codebook& codebook, const WeighterConfig& config, F f) {
  const auto n = static_cast<size_t>(codebook.n_codewords());
  const size_t kB = static_cast<size_t>(codebook.block);
  const size_t n_padded = (n + kB - 1) / kB * kB, n_blocks = n_padded / kB, n_groups = (n_blocks + kB - 1) / kB;
  const size_t n_gammas = gamma_grid(config).size(), order = static_cast<size_t>(codebook.lsf_order);
  // Candidates: at most max_candidates (all n only in whole-codebook mode).
  const size_t n_cand = config.max_candidates > 0 ? std::min(n, static_cast<size_t>(config.max_candidates)) : n;
  const size_t k_max = static_cast<size_t>(std::max(config.max_candidates, 0));
  f(s.distance, n_padded);
  f(s.cand, n_cand);
  f(s.cand_d, n_cand);
  f(s.chunk_v, n_gammas * kChunk);
  f(s.g_lsf_sum, n_gammas * order);
  f(s.g_wsum, n_gammas);
  f(s.heap, n_cand);  // a capacity: the subset search pushes up to n_cand pairs
  f(s.block_min, n_padded / 8);  // per unit of eight positions (select_nearest_blocked)
  f(s.keys, n_padded + kB);
  f(s.sel, n_padded / 8 + 1);  // per unit of eight positions
  f(s.edge, std::min<size_t>(n_padded + kB, kEdgeKeys));
  f(s.hist, kHistBins);
  f(s.probe, 2 * k_max);
  f(s.probe_mark, n_blocks / 8 + 2);  // a bit per block; a group reads its block / 8 bytes
  f(s.group_lb, std::max((n_groups + kB - 1) / kB * kB, 2 * k_max));  // also the probe's block minima
  f(s.group_order, 2 * n_groups);
  const size_t n_rank_words = k_max > static_cast<size_t>(kMaxHeapCandidates) ? (n + 63) / 64 : 0;
  f(s.rank_bits, n_rank_words);  // sort_by_codeword's bitmap, when k is large enough for it
  f(s.rank_base, n_rank_words);
}

void WeighterScratch::fit(const Codebook& codebook, const WeighterConfig& config) {
  for_each(*this, codebook, config, [](auto& v, size_t n) {
    using V = std::remove_reference_t<decltype(v)>;
    if constexpr (std::is_same_v<V, std::vector<std::pair<float, int32_t>>>) {
      v.reserve(n);
    } else if (v.size() < n) {
      v.assign(n, typename V::value_type{});
    }
  });
}

bool WeighterScratch::fits(const Codebook& codebook, const WeighterConfig& config) const {
  bool ok = true;
  for_each(*this, codebook, config, [&](const auto& v, size_t n) {
    using V = std::remove_cv_t<std::remove_reference_t<decltype(v)>>;
    if constexpr (std::is_same_v<V, std::vector<std::pair<float, int32_t>>>) ok &= v.capacity() >= n;
    else ok &= v.size() >= n;
  });
  return ok;
}

bool Weighter::share_scratch(WeighterScratch* scratch) {
  if (!codebook_) return false;
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  if (!scratch) {
    if (s_ != &own_scratch_) {
      own_scratch_.fit(cb, config_);
      s_ = &own_scratch_;
    }
    return true;
  }
  if (!scratch->fits(cb, config_)) return false;
  s_ = scratch;
  own_scratch_ = WeighterScratch{};
  return true;
}

void Weighter::fit_scratch(WeighterScratch& scratch) const {
  if (codebook_) scratch.fit(own_.lsf_order ? own_ : *codebook_, config_);
}

void Weighter::prepare(const Codebook& codebook, const WeighterConfig& config) {
  if (codebook.n_codewords() == 0) throw std::invalid_argument("weighter: empty codebook");
  if (config.max_candidates < 0) throw std::invalid_argument("weighter: max_candidates must be >= 0");
  gammas_ = gamma_grid(config);
  step_is_first_ = gammas_.size() > 1 && std::fabs((gammas_[1] - gammas_[0]) - gammas_[0]) < 1e-12;
  config_ = config;
  own_ = Codebook{};
  codebook_ = &codebook;
  if (!codebook.has_search_layout()) {
    own_ = codebook;
    own_.build_search_layout();
  }
  own_scratch_ = WeighterScratch{};
  own_scratch_.fit(own_.lsf_order ? own_ : codebook, config);  // sized for the layout searched
  s_ = &own_scratch_;
  prev_.assign(static_cast<size_t>(std::max(config.max_candidates, 0)), 0);
  n_prev_ = 0;
  h_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
  w_hat_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
}

// The k nearest of the searched codewords by (distance, index): one pass keeping a max-heap of the
// best k; a codeword enters only if it beats the worst kept one, so after the first k the pass is a
// compare per codeword. Writes s_->cand / s_->cand_d (unordered); returns through res.n_candidates.
int64_t Weighter::select_nearest(const int32_t* subset, int64_t n_search, const float* distance, float d_min, int64_t k) noexcept {
  s_->heap.clear();
  for (int64_t s = 0; s < n_search; ++s) {
    const std::pair<float, int32_t> e{distance[s], subset ? subset[s] : static_cast<int32_t>(s)};
    if (static_cast<int64_t>(s_->heap.size()) < k) {
      s_->heap.push_back(e);
      if (static_cast<int64_t>(s_->heap.size()) == k) std::make_heap(s_->heap.begin(), s_->heap.end());
    } else if (e < s_->heap.front()) {
      std::pop_heap(s_->heap.begin(), s_->heap.end());
      s_->heap.back() = e;
      std::push_heap(s_->heap.begin(), s_->heap.end());
    }
  }
  for (size_t c = 0; c < s_->heap.size(); ++c) {
    s_->cand[c] = s_->heap[c].second;
    s_->cand_d[c] = static_cast<double>(s_->heap[c].first) - d_min;
  }
  return static_cast<int64_t>(s_->heap.size());
}

// The k nearest of all codewords by (distance, index), from the blocked pass, in units of eight
// positions (a block of 8, or half a block of 16: the pass gives each half's minimum, so the scan
// below costs the same for both). T = the k-th smallest unit minimum: at least k units hold a
// codeword within T, so at least k codewords lie within T, and every codeword within T is in a unit
// whose minimum is within T. Collecting those blocks'
// codewords with d <= T and selecting their k smallest gives exactly the k a full sort would give, at
// the cost of a histogram over n/8 block minima and a scan of about k blocks; the final selection
// is a second histogram over the collected few hundred and a partial sort of one bin.
int64_t Weighter::select_nearest_blocked(int64_t n, const int32_t* order, const float* distance, const float* block_min,
                                         float d_min, int64_t k) noexcept {
  constexpr int64_t kB = 8;  // the unit
  const int64_t n_blocks = (n + kB - 1) / kB;
  float threshold = std::numeric_limits<float>::infinity();
  if (n_blocks > k) {
    // T: the upper edge of the histogram bin (from d_min) holding the k-th smallest block minimum
    // (>= it, so the guarantee holds).
    std::fill_n(s_->hist.begin(), kHistBins, 0u);
    const uint32_t lo_top = hist_top(d_min);
    for (int64_t b = 0; b < n_blocks; ++b) ++s_->hist[hist_bin(block_min[b], lo_top)];
    threshold = kth_bin_edge(s_->hist.data(), lo_top, k);
  }
  // Collected as 64-bit keys (distance bits, index): non-negative floats order as their bits, so
  // integer order is (distance, index) order.
  // Branch-free (which blocks and codewords pass is data, not a pattern a predictor learns): every
  // candidate is written, and the count advances only for those within T (and not padding).
  int64_t n_sel = 0;
  for (int64_t b = 0; b < n_blocks; ++b) {
    s_->sel[n_sel] = static_cast<int32_t>(b);
    n_sel += block_min[b] <= threshold;
  }
  size_t n_keys = 0;
  for (int64_t s = 0; s < n_sel; ++s) {
    const int64_t i0 = static_cast<int64_t>(s_->sel[s]) * kB;
    for (int64_t i = i0; i < i0 + kB; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &distance[i], 4);
      s_->keys[n_keys] = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(order[i]);  // codeword index
      n_keys += static_cast<size_t>((distance[i] <= threshold) & (i < n));
    }
  }
  collected_ += static_cast<int64_t>(n_keys);
  k = std::min<int64_t>(k, static_cast<int64_t>(n_keys));  // fewer only if distances were not finite
  if (static_cast<int64_t>(n_keys) > k && k > 0)
    k_smallest_keys(s_->keys.data(), n_keys, k, s_->hist.data(), s_->edge.data(), s_->edge.size());
  // In the bounded search's order (up to kMaxHeapCandidates by (distance, index), then to
  // kMaxBoundedCandidates by index): the softmax's sums then run in the same order either way
  // (bit-identical output).
  if (k <= kMaxHeapCandidates) std::sort(s_->keys.begin(), s_->keys.begin() + k);
  else if (k <= kMaxBoundedCandidates) sort_codeword_keys(k);
  keys_to_candidates(s_->keys.data(), k, d_min, s_->cand.data(), s_->cand_d.data());
  return k;  // fewer than asked when distances were not finite
}

double loudest_db(const std::vector<double>& e) {
  double m = -100.0;
  for (double v : e) m = std::max(m, v);
  return m;
}

bool Weighter::uses_energy() const {
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  return cb.has_energy() && config_.energy_weight > 0.0;
}

// The scratch's bitmap covers every codebook it was fitted for (empty when no config asks K > 64).
void Weighter::sort_codeword_keys(int64_t k) noexcept {
  sort_by_codeword(s_->keys.data(), k, s_->edge.data(), s_->rank_bits.data(), s_->rank_base.data(), s_->rank_bits.size());
}

// The bounded search's probe: every block holding one of the previous frame's nearest or its
// successor (the next codeword of its segment: speech moves on; up to kMaxHeapCandidates only: past
// it the nearest alone make the probe large enough, and synth at K = 256 ran 0.85x as long without
// the successors), listed in s_->probe and marked in s_->probe_mark (cleared by the caller). None
// before a frame that selected max_candidates.
int64_t Weighter::probe_blocks(const Codebook& cb) noexcept {
  const int64_t n = cb.n_codewords();
  int64_t n_probe = 0;
  if (n_prev_ < config_.max_candidates) return 0;
  const int shift = cb.block_shift();  // a shift, not a division by the run-time block
  auto add = [&](int32_t codeword) {  // branch-free: whether a block is new is data (it mispredicted)
    const int32_t b = cb.search_pos[codeword] >> shift;
    uint8_t& byte = s_->probe_mark[static_cast<size_t>(b) >> 3];
    const uint8_t bit = static_cast<uint8_t>(1u << (b & 7));
    s_->probe[n_probe] = b;
    n_probe += (byte & bit) == 0;
    byte |= bit;
  };
  for (int64_t c = 0; c < n_prev_; ++c) {
    add(prev_[c]);
    if (prev_[c] + 1 < n && config_.max_candidates <= kMaxHeapCandidates) add(prev_[c] + 1);
  }
  return n_probe;
}

// Eq. 5's inputs for one frame: h_k (kept in h_ for Eq. 7), and w and h as floats for the search, with
// the energy term as one more dimension. Returns the search's dimensions D.
int Weighter::query(const Codebook& cb, const double* lsf, double energy_norm, float* wf, float* hf) noexcept {
  const int order = cb.lsf_order;
  dsp::lsf_weights(lsf, order, h_.data());  // Eq. 5 h_k from the incoming frame
  double h_mean = 0.0;
  for (int k = 0; k < order; ++k) {
    hf[k] = static_cast<float>(h_[k]);
    wf[k] = static_cast<float>(lsf[k]);
    h_mean += h_[k] / order;
  }
  // The energy term as one more dimension of the search: weight beta * mean_k(h_k) on |e_t - e_i|
  // (weight 0 when off: a codebook with energy then searches its LSFs alone).
  const bool energy = cb.has_energy() && config_.energy_weight > 0.0 && std::isfinite(energy_norm);
  const int D = cb.search_dims();
  if (D > order) {
    hf[order] = energy ? static_cast<float>(config_.energy_weight * h_mean) : 0.0f;
    wf[order] = energy ? static_cast<float>(energy_norm) : 0.0f;
  }
  return D;
}

bool Weighter::full_pass() const noexcept {
  if (!codebook_) return false;
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  const bool select = config_.max_candidates > 0 && cb.n_codewords() > config_.max_candidates;
  return !(select && config_.bounded_search && config_.max_candidates <= kMaxBoundedCandidates);
}

WeighterResult Weighter::process(const double* lsf, double energy_norm, const int32_t* subset, int64_t n_subset,
                                 double* pcs) noexcept {
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  const int order = cb.lsf_order, n_pcs = cb.n_pcs;
  const float* L = cb.lsf_rad.data();
  const int64_t n_search = subset ? n_subset : cb.n_codewords();
  WeighterResult res;
  for (int k = 0; k < n_pcs; ++k) pcs[k] = 0.0;
  if (n_search <= 0) return res;

  float hf[dsp::kMaxLpcOrder + 1], wf[dsp::kMaxLpcOrder + 1];
  const int D = query(cb, lsf, energy_norm, wf, hf);
  const bool energy = cb.has_energy() && config_.energy_weight > 0.0 && std::isfinite(energy_norm);
  // Eq. 5: d_i = sum_k h_k |w_k - L_ik| (+ the energy term)
  float d_min = FLT_MAX;
  int64_t n_bounded = -1;  // the bounded search's selection (sorted), when it ran
  int64_t n_kept = 0;
  if (!subset) {
    const int64_t n_blocks = cb.n_blocks();
    // Bounded up to K = 256 (bench_kernels BM_WeighterOptimised: below the full pass), unless off.
    if (!full_pass()) {
      const int64_t n_probe = probe_blocks(cb);
      CellQuery cells;
      make_cell_query(cb, wf, hf, &cells);
      const BoundedSearch search{s_->probe.data(), n_probe,  s_->probe_mark.data(),    s_->keys.data(),
                                 s_->group_lb.data(),    s_->group_order.data(), s_->distance.data(), &cells,
                                 s_->hist.data(),        s_->edge.data(),       s_->edge.size()};
      int64_t offered = 0;
      n_bounded = cb.block == 16 ? bounded_nearest16(cb, wf, hf, config_.max_candidates, search, &n_kept, &offered)
                                 : bounded_nearest8(cb, wf, hf, config_.max_candidates, search, &n_kept, &offered);
      for (int64_t s = 0; s < n_probe; ++s) s_->probe_mark[static_cast<size_t>(s_->probe[s]) >> 3] = 0;
      collected_ += offered;
      if (n_bounded > kMaxHeapCandidates) {
        uint64_t nearest = s_->keys[0];
        for (int64_t c = 1; c < n_bounded; ++c) nearest = std::min(nearest, s_->keys[c]);
        d_min = std::min(key_distance(nearest), FLT_MAX);
        sort_codeword_keys(n_bounded);
      } else if (n_bounded > 0) {
        d_min = std::min(key_distance(s_->keys[0]), FLT_MAX);
      }
      keys_to_candidates(s_->keys.data(), n_bounded, d_min, s_->cand.data(), s_->cand_d.data());
    } else {
      n_kept = n_blocks;
      d_min = cb.block == 16 ? all_distances16(cb.lsf_blocked.data(), n_blocks, D, wf, hf, s_->distance.data(), s_->block_min.data())
                             : all_distances8(cb.lsf_blocked.data(), n_blocks, D, wf, hf, s_->distance.data(), s_->block_min.data());
    }
    searched_blocks_ += n_blocks;
    kept_blocks_ += n_kept;
  } else {
    const float* E = cb.energy.data();
    for (int64_t s = 0; s < n_search; ++s) {
      const float* li = L + static_cast<int64_t>(subset[s]) * order;
      float d = 0.0f;
      for (int k = 0; k < order; ++k) d += hf[k] * std::fabs(wf[k] - li[k]);
      if (energy) d += hf[order] * std::fabs(wf[order] - E[subset[s]]);
      s_->distance[s] = d;
      d_min = std::min(d_min, d);
    }
  }
  res.min_distance = d_min;
  return finish(cb, lsf, subset, n_search, n_bounded, s_->distance.data(), s_->block_min.data(), res, pcs);
}

// After Eq. 5: the selection, Eq. 6-8. distance / block_min: the searched codewords' distances (and,
// after a full pass, each unit of eight positions' minimum); res.min_distance = the smallest.
WeighterResult Weighter::finish(const Codebook& cb, const double* lsf, const int32_t* subset, int64_t n_search,
                                int64_t n_bounded, const float* distance, const float* block_min, WeighterResult res,
                                double* pcs) noexcept {
  const int order = cb.lsf_order, n_pcs = cb.n_pcs;
  const float* L = cb.lsf_rad.data();
  const float d_min = static_cast<float>(res.min_distance);
  const bool select = config_.max_candidates > 0 && n_search > config_.max_candidates;

  // Candidates: the max_candidates nearest, or all; either way within the exact pruning bound.
  const double prune = config_.prune_nats > 0.0 ? config_.prune_nats : std::numeric_limits<double>::infinity();
  const double cutoff = prune / gammas_.front();
  int64_t n_cand = 0;
  n_prev_ = 0;
  if (select) {
    // Only the candidates selected for this frame (fewer than max_candidates when distances were
    // not finite): the rest of s_->cand still holds the previous frame's.
    const int64_t n_sel = subset           ? select_nearest(subset, n_search, distance, d_min, config_.max_candidates)
                          : n_bounded >= 0 ? n_bounded
                                           : select_nearest_blocked(n_search, cb.search_order.data(), distance, block_min, d_min, config_.max_candidates);
    if (!subset) {  // the next frame's bound starts from these
      std::copy(s_->cand.begin(), s_->cand.begin() + n_sel, prev_.begin());
      n_prev_ = n_sel;
    }
    for (int64_t c = 0; c < n_sel; ++c) {
      if (s_->cand_d[c] > cutoff) continue;
      s_->cand[n_cand] = s_->cand[c];
      s_->cand_d[n_cand] = s_->cand_d[c];
      ++n_cand;
    }
  } else {
    for (int64_t s = 0; s < n_search; ++s) {
      const double dd = static_cast<double>(distance[s]) - d_min;
      if (dd > cutoff) continue;
      s_->cand[n_cand] = subset ? subset[s] : cb.search_order[s];
      s_->cand_d[n_cand] = dd;
      ++n_cand;
    }
  }
  res.n_candidates = n_cand;
  const float* F = cb.pcs.data();

  // Eq. 6-7: gamma search on the grid, criterion = Eq. 5 distance between w and w^. For every gamma
  // at once, chunk by chunk of candidates: numerators v_i = exp(-gamma (d_i - d_min)), advanced by
  // exp(-step (d_i - d_min)) from one gamma to the next, 0 where gamma (d_i - d_min) > prune_nats
  // (the exactness bound above); then sum_i v_i L_i and sum_i v_i for each gamma.
  // The candidates' rows, asked for now: they are scattered, often out of L1, and fetched one by one
  // they cost more than the softmax's arithmetic (the PC rows for Eq. 8, the LSF rows for Eq. 7).
  for (int64_t c = 0; c < n_cand; ++c) {
    const float* fi = F + static_cast<int64_t>(s_->cand[c]) * n_pcs;
    __builtin_prefetch(fi);
    __builtin_prefetch(fi + n_pcs - 1);
    const float* li = L + static_cast<int64_t>(s_->cand[c]) * order;
    __builtin_prefetch(li);
    __builtin_prefetch(li + order - 1);
  }
  const int n_g = static_cast<int>(gammas_.size());
  const double g_step = n_g > 1 ? gammas_[1] - gammas_[0] : 0.0;
  std::fill_n(s_->g_lsf_sum.begin(), n_g * order, 0.0);
  std::fill_n(s_->g_wsum.begin(), n_g, 0.0);
  double run[kChunk], step[kChunk];  // per candidate of a chunk: its v at the next gamma, and the step
  for (int64_t c0 = 0; c0 < n_cand; c0 += kChunk) {
    const int64_t m = std::min<int64_t>(kChunk, n_cand - c0);
    for (int64_t c = 0; c < m; ++c) {
      const double dd = s_->cand_d[c0 + c];
      run[c] = std::exp(-gammas_.front() * dd);
      step[c] = step_is_first_ ? run[c] : std::exp(-g_step * dd);
    }
    // Eq. 6 numerators, shifted by d_min, gamma by gamma: each candidate's v advanced by its step (the
    // same products in the same order as one candidate at a time, but independent across candidates).
    numerators(&s_->cand_d[c0], m, gammas_.data(), n_g, prune, run, step, s_->chunk_v.data());
    weighted_sums(s_->chunk_v.data(), n_g, kChunk, m, L, &s_->cand[c0], order, s_->g_lsf_sum.data(), s_->g_wsum.data());
  }
  double best_err = std::numeric_limits<double>::infinity();
  double best_gamma = gammas_.front();
  int best_g = 0;
  for (int g = 0; g < n_g; ++g) {
    double err = 0.0;
    for (int k = 0; k < order; ++k) err += h_[k] * std::fabs(lsf[k] - s_->g_lsf_sum[g * order + k] / s_->g_wsum[g]);  // Eq. 7 + Eq. 5
    if (err < best_err) {
      best_err = err;
      best_gamma = gammas_[g];
      best_g = g;
    }
  }
  res.gamma = best_gamma;
  res.lsf_error = best_err;

  // Eq. 8: p^ = sum_i v_i F_i / sum_i v_i at the chosen gamma (numerators kept from the search when
  // the candidates fit one chunk, else recomputed).
  const double* v_best = &s_->chunk_v[static_cast<size_t>(best_g) * kChunk];
  if (n_cand <= kChunk) {
    pc_sums(v_best, s_->cand.data(), n_cand, F, n_pcs, pcs);
  } else {
    for (int64_t c = 0; c < n_cand; ++c) {
      const double v = best_gamma * s_->cand_d[c] > prune ? 0.0 : std::exp(-best_gamma * s_->cand_d[c]);
      const float* fi = F + static_cast<int64_t>(s_->cand[c]) * n_pcs;
      for (int k = 0; k < n_pcs; ++k) pcs[k] += v * fi[k];
    }
  }
  for (int k = 0; k < n_pcs; ++k) pcs[k] /= s_->g_wsum[best_g];
  return res;
}

namespace {
constexpr size_t kQueryFloats = 2 * (dsp::kMaxLpcOrder + 1);  // a frame's w and h, as floats
constexpr int64_t kPassTileBytes = 24 * 1024;  // a tile of the shared pass: in L1 beside the distances it writes
constexpr int kMaxBatch = 64;
}  // namespace

WeighterBatch::WeighterBatch(int capacity)
    : capacity_(std::clamp(capacity, 1, kMaxBatch)), items_(static_cast<size_t>(capacity_)), group_(static_cast<size_t>(capacity_)),
      done_(static_cast<size_t>(capacity_)), query_(static_cast<size_t>(capacity_) * kQueryFloats) {}

void WeighterBatch::fit(const Codebook& codebook) {
  const size_t n_padded = static_cast<size_t>((codebook.n_codewords() + 15) / 16 * 16);  // either block size
  if (n_padded <= n_padded_) return;
  n_padded_ = n_padded;
  // Slots a few cache lines more apart than a power of two: the frames' writes at one tile then
  // fall in different L1 sets.
  d_stride_ = n_padded_ + 16 * 5;
  m_stride_ = n_padded_ / 8 + 16 * 3;
  distance_.assign(static_cast<size_t>(capacity_) * d_stride_, 0.0f);
  block_min_.assign(static_cast<size_t>(capacity_) * m_stride_, 0.0f);
}

bool WeighterBatch::add(Weighter* weighter, const double* lsf_rad, double energy_norm, double* pcs,
                        WeighterResult* result) noexcept {
  if (n_ == capacity_) return false;
  items_[static_cast<size_t>(n_++)] = Item{weighter, lsf_rad, energy_norm, pcs, result};
  return true;
}

void WeighterBatch::run() noexcept {
  auto alone = [](const Item& it) {
    const WeighterResult r = it.w->process(it.lsf, it.energy_norm, nullptr, 0, it.pcs);
    if (it.result) *it.result = r;
  };
  std::fill_n(done_.begin(), n_, uint8_t{0});
  for (int i = 0; i < n_; ++i) {
    if (done_[static_cast<size_t>(i)]) continue;
    const Item& first = items_[static_cast<size_t>(i)];
    const Codebook* cb = first.w->searched_codebook();
    // The frames that can share this one's pass: the same codebook searched in full, and room here.
    int n_group = 0;
    if (cb && first.w->full_pass() && static_cast<size_t>(cb->n_blocks() * cb->block) <= n_padded_)
      for (int j = i; j < n_; ++j) {
        const Item& it = items_[static_cast<size_t>(j)];
        if (!done_[static_cast<size_t>(j)] && it.w->searched_codebook() == cb && it.w->full_pass()) {
          group_[static_cast<size_t>(n_group++)] = j;
          done_[static_cast<size_t>(j)] = 1;
        }
      }
    if (n_group < 2) {
      alone(first);
      done_[static_cast<size_t>(i)] = 1;
      continue;
    }
    const int kB = cb->block, D = cb->search_dims();
    const int64_t n_blocks = cb->n_blocks();
    float d_min[kMaxBatch];
    for (int g = 0; g < n_group; ++g) {
      const Item& it = items_[static_cast<size_t>(group_[static_cast<size_t>(g)])];
      float* q = &query_[static_cast<size_t>(g) * kQueryFloats];
      it.w->query(*cb, it.lsf, it.energy_norm, q, q + kQueryFloats / 2);
      d_min[g] = FLT_MAX;
    }
    // Eq. 5 tile by tile: each tile's codewords for every frame of the group (the same terms in the
    // same order as process()'s pass: the same bits).
    const int64_t tile = std::max<int64_t>(4, kPassTileBytes / (int64_t{4} * kB * D) / 4 * 4);
    for (int64_t t0 = 0; t0 < n_blocks; t0 += tile) {
      const int64_t nb = std::min(tile, n_blocks - t0);
      const float* p = cb->lsf_blocked.data() + t0 * D * kB;
      for (int g = 0; g < n_group; ++g) {
        const float* q = &query_[static_cast<size_t>(g) * kQueryFloats];
        float* d = &distance_[static_cast<size_t>(g) * d_stride_ + static_cast<size_t>(t0 * kB)];
        float* bm = &block_min_[static_cast<size_t>(g) * m_stride_ + static_cast<size_t>(t0 * kB / 8)];
        const float m = kB == 16 ? all_distances16(p, nb, D, q, q + kQueryFloats / 2, d, bm)
                                 : all_distances8(p, nb, D, q, q + kQueryFloats / 2, d, bm);
        d_min[g] = std::min(d_min[g], m);
      }
    }
    for (int g = 0; g < n_group; ++g) {
      const Item& it = items_[static_cast<size_t>(group_[static_cast<size_t>(g)])];
      Weighter& w = *it.w;
      for (int k = 0; k < cb->n_pcs; ++k) it.pcs[k] = 0.0;
      w.searched_blocks_ += n_blocks;
      w.kept_blocks_ += n_blocks;
      WeighterResult res;
      res.min_distance = d_min[g];
      res = w.finish(*cb, it.lsf, nullptr, cb->n_codewords(), -1, &distance_[static_cast<size_t>(g) * d_stride_],
                     &block_min_[static_cast<size_t>(g) * m_stride_], res, it.pcs);
      if (it.result) *it.result = res;
    }
    shared_frames += n_group;
    ++passes;
  }
  n_ = 0;
}

WeighterResult reference_weigh(const Codebook& cb, const WeighterConfig& config, const double* w,
                               const int32_t* codewords, int64_t n_codewords, double* pcs, double energy_norm) {
  const int P = cb.lsf_order, K = cb.n_pcs;
  const int64_t N = codewords ? n_codewords : cb.n_codewords();
  auto lsf = [&](int64_t s, int k) { return static_cast<double>(cb.lsf_rad[(codewords ? codewords[s] : s) * P + k]); };
  auto pc = [&](int64_t s, int k) { return static_cast<double>(cb.pcs[(codewords ? codewords[s] : s) * K + k]); };
  std::vector<double> h(P), d(N);
  dsp::lsf_weights(w, P, h.data());
  const bool energy = cb.has_energy() && config.energy_weight > 0.0 && std::isfinite(energy_norm);
  double h_mean = 0.0;
  for (int k = 0; k < P; ++k) h_mean += h[k] / P;
  for (int64_t i = 0; i < N; ++i) {  // Eq. 5 (+ beta * mean(h) * |e_t - e_i|)
    d[i] = 0.0;
    for (int k = 0; k < P; ++k) d[i] += h[k] * std::fabs(w[k] - lsf(i, k));
    if (energy) d[i] += config.energy_weight * h_mean * std::fabs(energy_norm - cb.energy[codewords ? codewords[i] : i]);
  }
  WeighterResult res;
  res.n_candidates = N;
  res.min_distance = N ? *std::min_element(d.begin(), d.end()) : 0.0;
  res.lsf_error = std::numeric_limits<double>::infinity();
  for (double g : gamma_grid(config)) {  // Eq. 6-7
    std::vector<double> wh(P, 0.0);
    double z = 0.0;
    for (int64_t i = 0; i < N; ++i) z += std::exp(-g * (d[i] - res.min_distance));
    for (int64_t i = 0; i < N; ++i)
      for (int k = 0; k < P; ++k) wh[k] += std::exp(-g * (d[i] - res.min_distance)) / z * lsf(i, k);
    double e = 0.0;
    for (int k = 0; k < P; ++k) e += h[k] * std::fabs(w[k] - wh[k]);
    if (e < res.lsf_error) {
      res.lsf_error = e;
      res.gamma = g;
    }
  }
  double z = 0.0;  // Eq. 8
  for (int k = 0; k < K; ++k) pcs[k] = 0.0;
  for (int64_t i = 0; i < N; ++i) z += std::exp(-res.gamma * (d[i] - res.min_distance));
  for (int64_t i = 0; i < N; ++i)
    for (int k = 0; k < K; ++k) pcs[k] += std::exp(-res.gamma * (d[i] - res.min_distance)) / z * pc(i, k);
  return res;
}

}  // namespace speechface::models
