// speechface dsp, internal: what the analysis kernels share (analysis.cpp, lsf_roots.cpp).
#pragma once

#include <cstdint>

namespace speechface::dsp {

inline constexpr double kPi = 3.14159265358979323846;
#if defined(__GNUC__)
#define SF_DSP_INLINE __attribute__((always_inline))
#else
#define SF_DSP_INLINE
#endif
// GCC on x86-64 (not under TSan, not for Windows): kernels are also built for AVX2 and x86-64-v4,
// picked at load time. Windows has no ifunc for target_clones, and mingw's GCC does not align the stack
// for spilled 32- and 64-byte vectors (GCC PR 54412): the plain x86-64 build there (dsp/simd.cpp).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__) && !defined(_WIN32)
#define SF_DSP_WIDE 1
#endif
// W doubles (and 64-bit lane masks) as one SIMD value (GCC vector extensions): 4 = AVX2's width
// (two SSE registers in the plain build), 8 = AVX-512's.
template <int W>
struct DoubleLanes;
template <>
struct DoubleLanes<4> {
  typedef double D __attribute__((vector_size(32)));
  typedef int64_t L __attribute__((vector_size(32)));
};
template <>
struct DoubleLanes<8> {
  typedef double D __attribute__((vector_size(64)));
  typedef int64_t L __attribute__((vector_size(64)));
};
// The LSFs of a flat spectrum, evenly spaced in (0, pi): the fallback of a frame without roots.
inline void flat_lsf(int order, double* lsf_rad) noexcept {
  for (int k = 0; k < order; ++k) lsf_rad[k] = kPi * (k + 1) / (order + 1);
}
// The x86-64-v4 kernels (8 doubles a vector) run: the CPU has them and force_vector_lanes(4) is off.
bool wide_lanes() noexcept;

}  // namespace speechface::dsp
