// speechface models, inside the weigher: selection of the k nearest codewords from (distance,
// codeword) keys (kernels.h), a histogram of the distances' bits finding the k-th, and the softmax's
// codeword order. Internal.
#pragma once

#include "kernels.h"

namespace speechface::models::detail {

#ifdef SF_COMPRESS_X86
extern const bool g_avx512f;  // the CPU has AVX-512F (checked once, dsp/simd.h)
#else
constexpr bool g_avx512f = false;
#endif
// The upper edge (the largest float) of the histogram bin holding the k-th smallest counted value:
// >= it. +inf when that is the open-ended last bin.
float kth_bin_edge(const uint32_t* hist, uint32_t lo_top, int64_t k) noexcept;
// keys[0, k) made the k smallest of keys[0, n) (0 < k < n; in no order); hist: kHistBins counters,
// edge: room for n_edge_room keys.
void k_smallest_keys(uint64_t* keys, size_t n, int64_t k, uint32_t* hist, uint64_t* edge, size_t n_edge_room) noexcept;
// The k keys as candidates: codeword indices and distances - d_min.
void keys_to_candidates(const uint64_t* keys, int64_t k, float d_min, int32_t* cand, double* cand_d) noexcept;
// keys[0, k) in codeword order (tmp: room for k keys; bits, base: n_words words and counters).
void sort_by_codeword(uint64_t* keys, int64_t k, uint64_t* tmp, uint64_t* bits, uint32_t* base, size_t n_words) noexcept;
// The probe's keys within t, blocks of 16, appended at keys; returns the count (AVX-512 only: 0 else).
int64_t keys_within16_avx512(const float* distance, const int32_t* order, const int32_t* blocks, int64_t n_blocks, float t,
                             uint64_t* keys) noexcept;

}  // namespace speechface::models::detail
