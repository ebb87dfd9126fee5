#include "simd.h"

namespace speechface::simd {
namespace {
// Windows: none of the wide paths (mingw's GCC does not align the stack for AVX values: dsp/kernels.h).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(_WIN32)
struct Features {
  bool v4, f, vnni, avx2;
  Features() {
    __builtin_cpu_init();
    f = __builtin_cpu_supports("avx512f");
    v4 = f && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512cd") &&
         __builtin_cpu_supports("avx512dq");
    vnni = f && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vnni");
    avx2 = __builtin_cpu_supports("avx2");
  }
};
#else
struct Features {
  bool v4 = false, f = false, vnni = false, avx2 = false;
};
#endif
const Features& features() noexcept {
  static const Features f;  // first use: at load time, from the kernels' own flags
  return f;
}
}  // namespace

bool x86_64_v4() noexcept { return features().v4; }
bool avx512f() noexcept { return features().f; }
bool avx512_vnni() noexcept { return features().vnni; }
bool avx2() noexcept { return features().avx2; }

}  // namespace speechface::simd
