// speechface models, inside the weigher (models/weighter/): what its parts share. The clone sets
// the kernels are built for, the scratch sizes, the SIMD lane types and the selection keys. Internal:
// only models/weighter/*.cpp include it.
#pragma once

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <cstring>
#include <limits>

#include "models/weighter.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#define SF_COMPRESS_X86 1
#endif

// GCC: one build for x86-64-v4 (AVX-512: the same 8-lane vectors, with 32 registers and masked
// compares, and the same bits as v3, both fusing with FMA), one
// for x86-64-v3 (AVX2 + FMA), one for plain x86-64, picked at load time by what the CPU supports.
// Other compilers (clang for the fuzz build) and ThreadSanitizer builds (TSan cannot run an ifunc
// resolver before it is initialised) and Windows (no ifunc; dsp/kernels.h says why): the plain one.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__) && !defined(_WIN32)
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
namespace speechface::models::detail {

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


}  // namespace speechface::models::detail
