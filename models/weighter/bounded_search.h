// speechface models, inside the weigher: the bounded search, the k nearest codewords exactly with
// Eq. 5 computed in full for few of them. Internal.
#pragma once

#include "cell_bound.h"
#include "kernels.h"

namespace speechface::models::detail {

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

// The k nearest keys into s.heap (sorted ascending up to kMaxHeapCandidates, beyond it in no order);
// returns their count (< k only when fewer distances are finite). Per block size.
int64_t bounded_nearest8(const Codebook& cb, const float* w, const float* h, int64_t k, const BoundedSearch& s,
                         int64_t* n_started, int64_t* n_offered) noexcept;
int64_t bounded_nearest16(const Codebook& cb, const float* w, const float* h, int64_t k, const BoundedSearch& s,
                          int64_t* n_started, int64_t* n_offered) noexcept;

}  // namespace speechface::models::detail
