#include "cell_bound.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "dsp/simd.h"
#include "models/model.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define SF_CELL_X86 1
#endif
#if defined(__wasm_simd128__)
#include <wasm_simd128.h>
#define SF_CELL_WASM 1
#endif

namespace speechface::models {
namespace {

constexpr int kLaneBytes = 4;      // dimensions per 32-bit lane
constexpr int kQuadBytes = 64;     // a CellQuery quad: 16 lanes of 4
constexpr double kMaxAbsValue = 1.0e3;  // values beyond (corrupt, padding) do not widen the cells

// The cell of value v in dimension k, clamped to [lo, hi] (NaN: 0).
double cell_of(double v, double origin, double width, double lo, double hi) {
  if (std::isnan(v)) return 0.0;
  return std::clamp(std::floor((v - origin) / width), lo, hi);
}

#ifdef SF_CELL_X86
const bool g_vnni = simd::avx512_vnni();
const bool g_avx2 = simd::avx2();
#else
constexpr bool g_vnni = false, g_avx2 = false;
#endif
#ifdef SF_CELL_WASM
constexpr bool g_simd128 = true;  // the browser build is compiled for SIMD128 (-msimd128)
#else
constexpr bool g_simd128 = false;
#endif
bool g_plain = false;

// Blocks of 16 (AVX-512 VNNI's vpdpbusd) sum the bound exactly in 32 bits; blocks of 8 (AVX2) in
// 16-bit pairs with saturation. Saturation only lowers a sum: either is a bound.
bool exact_sums(int block) { return block == 16; }

// The plain kernel, for any block, with the SIMD kernel's arithmetic for that block so that its masks
// equal theirs: per 32-bit lane, exact (exact_sums), or pairs of byte products summed with signed
// 16-bit saturation (pmaddubsw), each pair's sums over the quads added with saturation (paddsw), then
// the two pairs added (pmaddwd). Lane j of `lanes`.
int32_t plain_bound(const uint8_t* lo, const uint8_t* hi, int lanes, int j, const CellQuery& q) {
  const bool exact = exact_sums(lanes);
  int32_t pair_sum[2] = {0, 0};
  for (int quad = 0; quad < q.quads; ++quad) {
    const int at = (quad * lanes + j) * kLaneBytes;
    for (int pair = 0; pair < 2; ++pair) {
      int32_t s16 = 0;
      for (int r = 2 * pair; r < 2 * pair + 2; ++r) {
        const int qi = quad * kQuadBytes + j * kLaneBytes + r;
        const int x = std::max(lo[at + r] - q.above[qi], 0) | std::max(q.below[qi] - hi[at + r], 0);
        s16 += x * q.weight[qi];
      }
      pair_sum[pair] = exact ? pair_sum[pair] + s16 : std::min(pair_sum[pair] + std::min(s16, 32767), 32767);
    }
  }
  return pair_sum[0] + pair_sum[1];
}
uint32_t plain_bounds(const uint8_t* lo, const uint8_t* hi, int lanes, const CellQuery& q, int32_t thr) {
  uint32_t mask = 0;
  for (int j = 0; j < lanes; ++j) mask |= static_cast<uint32_t>(plain_bound(lo, hi, lanes, j, q) <= thr) << j;
  return mask;
}

int plain_filter(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t keep, int32_t* out,
                 int* n_boxed) {
  const int B = cb.block, Q = q.quads;
  const size_t group_bytes = static_cast<size_t>(Q) * B * kLaneBytes;
  const uint8_t* box = cb.cell_box_lo.data() + g * group_bytes;
  uint32_t boxed = plain_bounds(box, cb.cell_box_hi.data() + g * group_bytes, B, q, thr) & keep;
  *n_boxed = __builtin_popcount(boxed);
  int n = 0;
  for (; boxed; boxed &= boxed - 1) {
    const int64_t b = g * B + __builtin_ctz(boxed);
    const uint8_t* codes = cb.cell_codes.data() + b * group_bytes;
    if (plain_bounds(codes, codes, B, q, thr)) out[n++] = static_cast<int32_t>(b);
  }
  return n;
}

#if defined(SF_CELL_X86) || defined(SF_CELL_WASM)
using FilterFn = int (*)(const Codebook&, int64_t, const CellQuery&, int32_t, uint32_t, int32_t*, int*);
// The kernel for Q quads (1..kMaxQuads).
template <template <int> class K>
FilterFn by_quads(int quads) {
  static constexpr FilterFn table[] = {K<1>::fn, K<2>::fn, K<3>::fn, K<4>::fn, K<5>::fn,
                                       K<6>::fn, K<7>::fn, K<8>::fn, K<9>::fn};
  static_assert(sizeof table / sizeof table[0] == CellQuery::kMaxQuads);
  return table[quads - 1];
}
#endif

#ifdef SF_CELL_WASM
// SIMD128 (the browser build): blocks of 8 with the AVX2 kernel's arithmetic, so that its masks equal
// the plain kernel's. wasm has no pmaddubsw: each lane's two byte pairs are summed exactly in 32 bits
// (i32x4.dot_i16x8_s of the widened bytes: products of at most 255 x 127), then saturated to 16 bits
// and accumulated with saturation as pmaddubsw and paddsw would (every term is >= 0, so signed
// saturation is a min with 32767). 16 bytes are four lanes; the query's bytes are the same in every
// lane, so one vector of them serves both halves of a quad.
inline void accumulate4(v128_t x, v128_t w16, v128_t* pairs01, v128_t* pairs23) {
  const v128_t lim = wasm_i32x4_splat(32767);
  const v128_t p01 = wasm_i32x4_dot_i16x8(wasm_u16x8_extend_low_u8x16(x), w16);   // lanes 0, 1: pair 0, pair 1
  const v128_t p23 = wasm_i32x4_dot_i16x8(wasm_u16x8_extend_high_u8x16(x), w16);  // lanes 2, 3
  *pairs01 = wasm_i32x4_min(wasm_i32x4_add(*pairs01, wasm_i32x4_min(p01, lim)), lim);
  *pairs23 = wasm_i32x4_min(wasm_i32x4_add(*pairs23, wasm_i32x4_min(p23, lim)), lim);
}
// Four lanes' bounds (pair 0 + pair 1) <= t, as four mask bits.
inline uint32_t within4(v128_t pairs01, v128_t pairs23, v128_t t) {
  const v128_t pair0 = wasm_i32x4_shuffle(pairs01, pairs23, 0, 2, 4, 6), pair1 = wasm_i32x4_shuffle(pairs01, pairs23, 1, 3, 5, 7);
  return wasm_i32x4_bitmask(wasm_i32x4_le(wasm_i32x4_add(pair0, pair1), t));
}
// The eight lanes of a quad: lo/hi the boxes' (or a block's codes, twice), 32 bytes each.
inline void quad8(const uint8_t* lo, const uint8_t* hi, v128_t above, v128_t below, v128_t w16, v128_t acc[4]) {
  const v128_t x0 = wasm_v128_or(wasm_u8x16_sub_sat(wasm_v128_load(lo), above), wasm_u8x16_sub_sat(below, wasm_v128_load(hi)));
  const v128_t x1 = wasm_v128_or(wasm_u8x16_sub_sat(wasm_v128_load(lo + 16), above), wasm_u8x16_sub_sat(below, wasm_v128_load(hi + 16)));
  accumulate4(x0, w16, &acc[0], &acc[1]);
  accumulate4(x1, w16, &acc[2], &acc[3]);
}
template <int Q>
int filter8_simd128(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t keep, int32_t* out,
                    int* n_boxed) {
  constexpr int B = 8;
  constexpr size_t kGroupBytes = static_cast<size_t>(Q) * B * kLaneBytes;
  v128_t above[Q], below[Q], w16[Q];
  for (int i = 0; i < Q; ++i) {
    above[i] = wasm_v128_load(q.above + i * kQuadBytes);
    below[i] = wasm_v128_load(q.below + i * kQuadBytes);
    w16[i] = wasm_i16x8_extend_low_i8x16(wasm_v128_load(q.weight + i * kQuadBytes));  // a lane's 4 weights, twice
  }
  const v128_t t = wasm_i32x4_splat(thr);
  const uint8_t* lo = cb.cell_box_lo.data() + g * kGroupBytes;
  const uint8_t* hi = cb.cell_box_hi.data() + g * kGroupBytes;
  v128_t acc[4] = {wasm_i32x4_splat(0), wasm_i32x4_splat(0), wasm_i32x4_splat(0), wasm_i32x4_splat(0)};
  for (int i = 0; i < Q; ++i) quad8(lo + i * 32, hi + i * 32, above[i], below[i], w16[i], acc);
  uint32_t boxed = (within4(acc[0], acc[1], t) | within4(acc[2], acc[3], t) << 4) & keep;
  *n_boxed = __builtin_popcount(boxed);
  int n = 0;
  for (; boxed; boxed &= boxed - 1) {
    const int64_t b = g * B + __builtin_ctz(boxed);
    const uint8_t* codes = cb.cell_codes.data() + b * kGroupBytes;
    v128_t a[4] = {wasm_i32x4_splat(0), wasm_i32x4_splat(0), wasm_i32x4_splat(0), wasm_i32x4_splat(0)};
    for (int i = 0; i < Q; ++i) quad8(codes + i * 32, codes + i * 32, above[i], below[i], w16[i], a);
    out[n] = static_cast<int32_t>(b);
    n += (within4(a[0], a[1], t) | within4(a[2], a[3], t)) != 0;
  }
  return n;
}
template <int Q>
struct Filter8Simd128 { static constexpr FilterFn fn = &filter8_simd128<Q>; };
#endif

#ifdef SF_CELL_X86
#define SF_AVX512_VNNI __attribute__((target("avx512f,avx512bw,avx512vnni")))
#define SF_AVX2 __attribute__((target("avx2")))

// The kernels are built per number of quads Q (the search dimensions / 4, rounded up), so that the
// frame's constants stay in registers across a group's blocks. Per quad: the cells' distance beyond
// one, max(lo - above, 0) | max(below - hi, 0) (at most one is nonzero), times hq, the four products
// of a lane added to it in 32 bits (vpdpbusd: exact), the even and the odd quads in two sums added at
// the end (exact either way; each chain of dependent vpdpbusd half as long, so two run at once). The
// AVX2 kernel (blocks of 8): pairs summed
// (pmaddubsw) and accumulated with saturation (paddsw); at the end the pairs summed to 32-bit lanes.
template <int Q>
SF_AVX512_VNNI int filter16(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t keep, int32_t* out,
                            int* n_boxed) {
  constexpr int B = 16;
  constexpr size_t kGroupBytes = static_cast<size_t>(Q) * B * kLaneBytes;
  __m512i above[Q], below[Q], weight[Q];
  for (int i = 0; i < Q; ++i) {
    above[i] = _mm512_load_si512(q.above + i * kQuadBytes);
    below[i] = _mm512_load_si512(q.below + i * kQuadBytes);
    weight[i] = _mm512_load_si512(q.weight + i * kQuadBytes);
  }
  const __m512i t = _mm512_set1_epi32(thr);
  const uint8_t* lo = cb.cell_box_lo.data() + g * kGroupBytes;
  const uint8_t* hi = cb.cell_box_hi.data() + g * kGroupBytes;
  __m512i acc[2] = {_mm512_setzero_si512(), _mm512_setzero_si512()};
  for (int i = 0; i < Q; ++i) {
    const __m512i l = _mm512_loadu_si512(lo + i * kQuadBytes), h = _mm512_loadu_si512(hi + i * kQuadBytes);
    const __m512i x = _mm512_or_si512(_mm512_subs_epu8(l, above[i]), _mm512_subs_epu8(below[i], h));
    acc[i & 1] = _mm512_dpbusd_epi32(acc[i & 1], x, weight[i]);
  }
  uint32_t boxed = _mm512_cmple_epi32_mask(_mm512_add_epi32(acc[0], acc[1]), t) & keep;
  *n_boxed = __builtin_popcount(boxed);
  int n = 0;
  for (; boxed; boxed &= boxed - 1) {
    const int64_t b = g * B + __builtin_ctz(boxed);
    const uint8_t* codes = cb.cell_codes.data() + b * kGroupBytes;
    __m512i a[2] = {_mm512_setzero_si512(), _mm512_setzero_si512()};
    for (int i = 0; i < Q; ++i) {
      const __m512i c = _mm512_loadu_si512(codes + i * kQuadBytes);
      const __m512i x = _mm512_or_si512(_mm512_subs_epu8(c, above[i]), _mm512_subs_epu8(below[i], c));
      a[i & 1] = _mm512_dpbusd_epi32(a[i & 1], x, weight[i]);
    }
    out[n] = static_cast<int32_t>(b);
    n += _mm512_cmple_epi32_mask(_mm512_add_epi32(a[0], a[1]), t) != 0;
  }
  return n;
}

SF_AVX2 __attribute__((always_inline)) inline uint32_t within256(__m256i acc16, __m256i t) {
  const __m256i acc = _mm256_madd_epi16(acc16, _mm256_set1_epi16(1));
  return ~static_cast<uint32_t>(_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(acc, t)))) & 0xffu;
}

template <int Q>
SF_AVX2 int filter8(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t keep, int32_t* out,
                    int* n_boxed) {
  constexpr int B = 8;
  constexpr size_t kGroupBytes = static_cast<size_t>(Q) * B * kLaneBytes;
  auto load = [](const void* p) SF_AVX2 { return _mm256_loadu_si256(static_cast<const __m256i*>(p)); };
  __m256i above[Q], below[Q], weight[Q];
  for (int i = 0; i < Q; ++i) {
    above[i] = load(q.above + i * kQuadBytes);
    below[i] = load(q.below + i * kQuadBytes);
    weight[i] = load(q.weight + i * kQuadBytes);
  }
  const __m256i t = _mm256_set1_epi32(thr);
  const uint8_t* lo = cb.cell_box_lo.data() + g * kGroupBytes;
  const uint8_t* hi = cb.cell_box_hi.data() + g * kGroupBytes;
  __m256i acc = _mm256_setzero_si256();
  for (int i = 0; i < Q; ++i) {
    const __m256i x = _mm256_or_si256(_mm256_subs_epu8(load(lo + i * 32), above[i]), _mm256_subs_epu8(below[i], load(hi + i * 32)));
    acc = _mm256_adds_epi16(acc, _mm256_maddubs_epi16(x, weight[i]));
  }
  uint32_t boxed = within256(acc, t) & keep;
  *n_boxed = __builtin_popcount(boxed);
  int n = 0;
  for (; boxed; boxed &= boxed - 1) {
    const int64_t b = g * B + __builtin_ctz(boxed);
    const uint8_t* codes = cb.cell_codes.data() + b * kGroupBytes;
    __m256i a = _mm256_setzero_si256();
    for (int i = 0; i < Q; ++i) {
      const __m256i c = load(codes + i * 32);
      const __m256i x = _mm256_or_si256(_mm256_subs_epu8(c, above[i]), _mm256_subs_epu8(below[i], c));
      a = _mm256_adds_epi16(a, _mm256_maddubs_epi16(x, weight[i]));
    }
    out[n] = static_cast<int32_t>(b);
    n += within256(a, t) != 0;
  }
  return n;
}

template <int Q>
struct Filter16 { static constexpr FilterFn fn = &filter16<Q>; };
template <int Q>
struct Filter8 { static constexpr FilterFn fn = &filter8<Q>; };
#endif

// The kernel for blocks of `block` and `quads` quads on this CPU (plain when forced or missing).
CellQuery::Filter filter_for(int block, int quads) noexcept {
#ifdef SF_CELL_X86
  if (!g_plain) {
    if (block == 16 && g_vnni) return by_quads<Filter16>(quads);
    if (block == 8 && g_avx2) return by_quads<Filter8>(quads);
  }
#endif
#ifdef SF_CELL_WASM
  if (!g_plain && block == 8) return by_quads<Filter8Simd128>(quads);
#endif
  return &plain_filter;
}
// The group's blocks that exist (the last group may be short).
uint32_t blocks_of(const Codebook& cb, int64_t g) noexcept {
  const int64_t n_real = std::min<int64_t>(cb.block, cb.n_blocks() - g * cb.block);
  return n_real >= 32 ? ~0u : ((1u << n_real) - 1u);
}
}  // namespace

int32_t CellQuery::threshold(double thr) const noexcept {
  // thr / scale by a multiplication, rounded up by far more than its rounding error: a threshold one
  // too high only keeps more, one too low could drop a codeword at the boundary.
  const double v = thr * inv_scale * (1.0 + 1e-12);
  if (!(v < static_cast<double>(std::numeric_limits<int32_t>::max()))) return std::numeric_limits<int32_t>::max();
  return v < 0.0 ? -1 : static_cast<int32_t>(v);  // truncation: floor for v >= 0
}

void make_cell_query(const Codebook& cb, const float* w, const float* h, CellQuery* q) noexcept {
  const int D = cb.search_dims(), Q = cb.cell_quads();
  q->quads = Q;
  q->filter = filter_for(cb.block, Q);
  q->last_group = cb.n_groups() - 1;
  q->all_blocks = blocks_of(cb, 0);
  q->last_blocks = blocks_of(cb, q->last_group);
  double hs[4 * CellQuery::kMaxQuads] = {};
  double h_max = 0.0;
  for (int k = 0; k < D; ++k) {
    const bool ok = std::isfinite(w[k]) && std::isfinite(h[k]) && h[k] > 0.0f;
    hs[k] = ok ? static_cast<double>(h[k]) * cb.cell_width[k] : 0.0;
    if (std::isfinite(hs[k])) h_max = std::max(h_max, hs[k]);
    else hs[k] = 0.0;
  }
  q->scale = h_max > 0.0 ? h_max / 127.0 : 0.0;
  q->inv_scale = h_max > 0.0 ? 127.0 / h_max : std::numeric_limits<double>::infinity();
  for (int quad = 0; quad < Q; ++quad) {
    uint8_t above[kLaneBytes] = {}, below[kLaneBytes] = {};
    int8_t weight[kLaneBytes] = {};
    for (int r = 0; r < kLaneBytes; ++r) {
      const int k = 4 * quad + r;
      if (k < D && hs[k] > 0.0 && q->scale > 0.0) {
        // The cell by a multiplication (the codewords' by a division): the two can differ by one cell
        // only within rounding of a cell's edge, where the bound's "- 1" covers it.
        const double at = (w[k] - cb.cell_origin[k]) * cb.cell_inv_width[k];
        const int cell = at < 0.0 ? -1 : at < 256.0 ? static_cast<int>(at) : 256;
        above[r] = static_cast<uint8_t>(std::min(cell + 1, 255));
        below[r] = static_cast<uint8_t>(std::max(cell - 1, 0));
        weight[r] = static_cast<int8_t>(std::min(static_cast<int>(hs[k] * q->inv_scale), 127));  // >= 0: truncation is floor
      }
    }
    uint32_t a4, b4, w4;  // the four bytes, then in every lane
    std::memcpy(&a4, above, kLaneBytes);
    std::memcpy(&b4, below, kLaneBytes);
    std::memcpy(&w4, weight, kLaneBytes);
    uint32_t a16[16], b16[16], w16[16];
    for (int lane = 0; lane < 16; ++lane) a16[lane] = a4, b16[lane] = b4, w16[lane] = w4;
    std::memcpy(q->above + quad * kQuadBytes, a16, sizeof a16);
    std::memcpy(q->below + quad * kQuadBytes, b16, sizeof b16);
    std::memcpy(q->weight + quad * kQuadBytes, w16, sizeof w16);
  }
}

int cell_filter_group(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t skip, int32_t* out,
                      int* n_boxed) noexcept {
  return filter_for(cb.block, q.quads)(cb, g, q, thr, ~skip & blocks_of(cb, g), out, n_boxed);
}

int32_t cell_bound_of(const Codebook& cb, int64_t pos, const CellQuery& q) noexcept {
  const int B = cb.block;
  const size_t block_bytes = static_cast<size_t>(q.quads) * B * kLaneBytes;
  const uint8_t* codes = cb.cell_codes.data() + (pos / B) * block_bytes;
  return plain_bound(codes, codes, B, static_cast<int>(pos % B), q);
}

int32_t cell_box_bound_of(const Codebook& cb, int64_t b, const CellQuery& q) noexcept {
  const int B = cb.block;
  const size_t group_bytes = static_cast<size_t>(q.quads) * B * kLaneBytes;
  const int64_t g = b / B;
  return plain_bound(cb.cell_box_lo.data() + g * group_bytes, cb.cell_box_hi.data() + g * group_bytes, B,
                     static_cast<int>(b % B), q);
}

void force_plain_cell_kernel(bool plain) noexcept { g_plain = plain; }

bool has_simd_cell_kernel(int block) noexcept { return block == 16 ? g_vnni : block == 8 && (g_avx2 || g_simd128); }

const char* cell_kernel(int block) noexcept {
  if (!g_plain && block == 16 && g_vnni) return "avx512vnni";
  if (!g_plain && block == 8 && g_avx2) return "avx2";
  if (!g_plain && block == 8 && g_simd128) return "simd128";
  return "plain";
}

void build_cell_codes(Codebook& cb) {
  const int D = cb.search_dims(), Q = cb.cell_quads(), B = cb.block, order = cb.lsf_order;
  if (Q > CellQuery::kMaxQuads) throw std::invalid_argument("codebook: too many dimensions for the cell bound");
  const int64_t n = cb.n_codewords(), nb = cb.n_blocks(), ng = cb.n_groups();
  auto value = [&](int64_t i, int k) -> double { return k < order ? cb.lsf_rad[i * order + k] : cb.energy[i]; };
  cb.cell_origin.assign(D, 0.0);
  cb.cell_width.assign(D, 1.0);
  cb.cell_inv_width.assign(D, 1.0);
  for (int k = 0; k < D; ++k) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int64_t i = 0; i < n; ++i) {
      const double v = value(i, k);
      if (std::fabs(v) <= kMaxAbsValue) lo = std::min(lo, v), hi = std::max(hi, v);  // not NaN, not corrupt
    }
    if (hi > lo) {
      cb.cell_origin[k] = lo;
      cb.cell_width[k] = (hi - lo) / 256.0;  // the highest value on the last cell's upper edge
      cb.cell_inv_width[k] = 1.0 / cb.cell_width[k];
    } else if (hi == lo) {
      cb.cell_origin[k] = lo;
    }
  }
  const size_t block_bytes = static_cast<size_t>(Q) * B * kLaneBytes;
  cb.cell_codes.assign(static_cast<size_t>(nb) * block_bytes, 0);
  cb.cell_box_lo.assign(static_cast<size_t>(ng) * block_bytes, 255);
  cb.cell_box_hi.assign(cb.cell_box_lo.size(), 0);
  for (int64_t p = 0; p < n; ++p) {
    const int32_t cw = cb.search_order[p];
    if (cw < 0) continue;
    const int64_t b = p / B, j = p % B, g = b / B, jb = b % B;
    for (int k = 0; k < 4 * Q; ++k) {
      const uint8_t c =
          k < D ? static_cast<uint8_t>(cell_of(value(cw, k), cb.cell_origin[k], cb.cell_width[k], 0.0, 255.0)) : 0;
      cb.cell_codes[b * block_bytes + ((k / 4) * B + j) * kLaneBytes + k % 4] = c;
      const size_t box = g * block_bytes + ((k / 4) * B + jb) * kLaneBytes + k % 4;
      cb.cell_box_lo[box] = std::min(cb.cell_box_lo[box], c);
      cb.cell_box_hi[box] = std::max(cb.cell_box_hi[box], c);
    }
  }
}

}  // namespace speechface::models
