// speechface models: the bounded search's coarse lower bound of Eq. 5 (beyond the paper: it only
// skips work, never changes a result; see weighter.h).
//
// Each search dimension k is cut into 256 equal cells of width s_k over the codebook's values
// (Codebook::cell_origin / cell_width); a codeword is stored as its cell numbers c_ik, one byte per
// dimension, and a block as the lowest and highest cells of its codewords. A frame's w_k lies in cell
// q_k; a value in cell c is then at least (|q_k - c| - 1) cells away from it (values outside the range
// take the nearest end cell, which keeps this true). With integer weights hq_k <= h_k s_k / scale
// (7 bits, per frame):
//   bound_i = scale * sum_k hq_k max(|q_k - c_ik| - 1, 0) <= sum_k h_k |w_k - L_ik| = d_i (Eq. 5),
// and a block's bound (its boxes' cells) is <= every bound_i in it. The bound reads a quarter of the
// bytes of Eq. 5 in floats and sums 64 terms per AVX-512 VNNI instruction (vpdpbusd, exact in 32
// bits; blocks of 8 by AVX2's pmaddubsw, whose saturation only lowers it: still a bound). On the
// built-in test data, at the 20th nearest's distance it keeps
// about 0.3 % of the codewords (tests/unit/test_weighter.cpp).
//
// Layout (Codebook::cell_codes): four dimensions per 32-bit lane, one lane per codeword of a block:
// byte ((b * quads + q) * block + j) * 4 + r is the cell of dimension 4q + r of the block's j-th
// codeword (0 past the search dimensions). cell_box_lo / cell_box_hi: the same with the blocks of a
// group of `block` blocks as the lanes.
// Threads: all read-only after Codebook::build_search_layout(); real-time safe.
#pragma once

#include <cstdint>

#include "dsp/analysis.h"

namespace speechface::models {

struct Codebook;

// One frame's side of the bound: per dimension the cells just above and below q_k (clamped to 0..255)
// and hq_k, each repeated over 16 lanes (64 bytes per four dimensions).
struct CellQuery {
  static constexpr int kMaxQuads = (dsp::kMaxLpcOrder + 1 + 3) / 4;
  alignas(64) uint8_t above[kMaxQuads * 64];  // min(q_k + 1, 255)
  alignas(64) uint8_t below[kMaxQuads * 64];  // max(q_k - 1, 0)
  alignas(64) int8_t weight[kMaxQuads * 64];  // hq_k, 0..127
  double scale = 0.0, inv_scale = 0.0;        // Eq. 5 units per integer unit of the bound, and 1 / it
  int quads = 0;
  // This CPU's cell_filter_group kernel for the codebook's blocks and these quads, and the masks of
  // the blocks that exist in a group (the last may be short), for cell_filter().
  using Filter = int (*)(const Codebook&, int64_t, const CellQuery&, int32_t, uint32_t, int32_t*, int*);
  Filter filter = nullptr;
  int64_t last_group = 0;
  uint32_t all_blocks = 0, last_blocks = 0;
  // The integer bound at or below which a codeword may lie within distance `thr` (the k-th so far,
  // with slack): bound_int <= threshold(thr) iff scale * bound_int <= thr. INT32_MAX for +inf or NaN.
  int32_t threshold(double thr) const noexcept;
};

// w, h: the frame's Eq. 5 inputs as the search has them (floats, search_dims() of each). Non-finite
// w_k or h_k, or h_k < 0: weight 0 (that dimension left out of the bound). Real-time safe.
void make_cell_query(const Codebook& cb, const float* w, const float* h, CellQuery* q) noexcept;

// Group g's blocks (g * block + j for bit j), except those in `skip`: those whose box bound is within
// `thr` and hold a codeword whose bound is within it, written to out in block order (at most `block`).
// Returns their count. *n_boxed: how many passed the box bound (for the search's counters).
int cell_filter_group(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t skip, int32_t* out,
                      int* n_boxed) noexcept;

// cell_filter_group by the kernel make_cell_query chose, inline (the bounded search's loop over groups).
inline int cell_filter(const Codebook& cb, int64_t g, const CellQuery& q, int32_t thr, uint32_t skip, int32_t* out,
                       int* n_boxed) noexcept {
  return q.filter(cb, g, q, thr, ~skip & (g == q.last_group ? q.last_blocks : q.all_blocks), out, n_boxed);
}

// Fills cb.cell_* from its search layout (search_order, block): Codebook::build_search_layout's last step.
void build_cell_codes(Codebook& cb);

// The integer bound of the codeword at search position pos, and of block b's box (plain arithmetic, the
// kernels' to the bit). For tests.
int32_t cell_bound_of(const Codebook& cb, int64_t pos, const CellQuery& q) noexcept;
int32_t cell_box_bound_of(const Codebook& cb, int64_t b, const CellQuery& q) noexcept;

// Tests: 1 runs the plain C++ kernel whatever the CPU has, 0 (the default) the fastest it supports.
void force_plain_cell_kernel(bool plain) noexcept;
// Which cell_filter_group kernel runs for blocks of `block`: "avx512vnni" (16), "avx2" (8) or "plain";
// has_simd_cell_kernel: whether this CPU has the SIMD kernel for that block.
bool has_simd_cell_kernel(int block) noexcept;
const char* cell_kernel(int block) noexcept;

}  // namespace speechface::models
