// speechface: the x86 features the kernels are chosen by, each checked once per process. The one place
// that asks the CPU: the dsp analysis (x86-64-v4 vectors), the weigher's selection (AVX-512F), its
// cell bound (AVX-512 VNNI, AVX2) and the codebook's block size all read these. Other CPUs and
// compilers: false (the plain kernels).
#pragma once

namespace speechface::simd {

bool x86_64_v4() noexcept;    // what GCC's x86-64-v4 clones need: AVX-512 F, VL, BW, CD, DQ
bool avx512f() noexcept;
bool avx512_vnni() noexcept;  // AVX-512 F, BW and VNNI (vpdpbusd)
bool avx2() noexcept;

}  // namespace speechface::simd
