#include "softmax.h"

#include <cmath>
#include <stdexcept>

#include "selection.h"

namespace speechface::models::detail {

// For each of n_g gammas: out[g][k] += sum_c v[g][c] L[cand[c]][k], wsum[g] += sum_c v[g][c], over m
// candidates (v rows of stride v_stride; L: the codebook's rows of `order` LSFs, read as floats and
// widened, exactly: a copy of the rows as doubles, or a gather from the blocked layout, cost more
// than these sums at K = 256). Order 20 (the default): the sums held in registers (a fixed order
// lets the compiler keep them there); other orders use the generic loop. Real-time safe; cloned
// like the above.
// G gammas at a time (5, as the default grid's 10 divide): each gamma's sums in candidate order as
// alone (the same bits), G independent chains (one gamma's chain is as long as the candidates, so a
// single one is bound by the add latency at K = 256).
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

}  // namespace speechface::models::detail

namespace speechface::models {

using namespace detail;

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

}  // namespace speechface::models
