#include "selection.h"

#include "dsp/simd.h"

namespace speechface::models::detail {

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
const bool g_avx512f = simd::avx512f();
// The same, 8 keys at a time: each side compressed in a register and stored under a mask of its count
// (a compress straight to memory is microcoded on some CPUs, AMD's Zen 4 among them; maskz shifts: GCC 12 warns of the plain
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
// stored at its rank, the number of codewords set below its own in a bitmap of the k (one pass over
// a small bitmap instead of the radix sort's passes over the keys). Else an LSD radix sort, a byte a
// pass, as many passes as the largest index has bytes.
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
int64_t keys_within16_avx512(const float*, const int32_t*, const int32_t*, int64_t, float, uint64_t*) noexcept { return 0; }
#endif

}  // namespace speechface::models::detail
