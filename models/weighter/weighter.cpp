#include <cmath>
#include <stdexcept>

#include "bounded_search.h"
#include "cell_bound.h"
#include "distances.h"
#include "dsp/analysis.h"
#include "selection.h"
#include "softmax.h"

namespace speechface::models {

using namespace detail;

// Every member at once, each with the size this codebook and config need, to f(vector, size).
template <class Scratch, class F>
void WeighterScratch::for_each(Scratch& s, const Codebook& codebook, const WeighterConfig& config, F f) {
  const auto n = static_cast<size_t>(codebook.n_codewords());
  const size_t kB = static_cast<size_t>(codebook.block);
  const size_t n_padded = (n + kB - 1) / kB * kB, n_blocks = n_padded / kB, n_groups = (n_blocks + kB - 1) / kB;
  const size_t n_gammas = gamma_grid(config).size(), order = static_cast<size_t>(codebook.lsf_order);
  // Candidates: at most max_candidates (all n only in whole-codebook mode).
  const size_t n_cand = config.max_candidates > 0 ? std::min(n, static_cast<size_t>(config.max_candidates)) : n;
  const size_t k_max = static_cast<size_t>(std::max(config.max_candidates, 0));
  f(s.distance, n_padded);
  f(s.cand, n_cand);
  f(s.cand_d, n_cand);
  f(s.chunk_v, n_gammas * kChunk);
  f(s.g_lsf_sum, n_gammas * order);
  f(s.g_wsum, n_gammas);
  f(s.heap, n_cand);  // a capacity: the subset search pushes up to n_cand pairs
  f(s.block_min, n_padded / 8);  // per unit of eight positions (select_nearest_blocked)
  f(s.keys, n_padded + kB);
  f(s.sel, n_padded / 8 + 1);  // per unit of eight positions
  f(s.edge, std::min<size_t>(n_padded + kB, kEdgeKeys));
  f(s.hist, kHistBins);
  f(s.probe, 2 * k_max);
  f(s.probe_mark, n_blocks / 8 + 2);  // a bit per block; a group reads its block / 8 bytes
  f(s.group_lb, std::max((n_groups + kB - 1) / kB * kB, 2 * k_max));  // also the probe's block minima
  f(s.group_order, 2 * n_groups);
  const size_t n_rank_words = k_max > static_cast<size_t>(kMaxHeapCandidates) ? (n + 63) / 64 : 0;
  f(s.rank_bits, n_rank_words);  // sort_by_codeword's bitmap, when k is large enough for it
  f(s.rank_base, n_rank_words);
}

void WeighterScratch::fit(const Codebook& codebook, const WeighterConfig& config) {
  for_each(*this, codebook, config, [](auto& v, size_t n) {
    using V = std::remove_reference_t<decltype(v)>;
    if constexpr (std::is_same_v<V, std::vector<std::pair<float, int32_t>>>) {
      v.reserve(n);
    } else if (v.size() < n) {
      v.assign(n, typename V::value_type{});
    }
  });
}

bool WeighterScratch::fits(const Codebook& codebook, const WeighterConfig& config) const {
  bool ok = true;
  for_each(*this, codebook, config, [&](const auto& v, size_t n) {
    using V = std::remove_cv_t<std::remove_reference_t<decltype(v)>>;
    if constexpr (std::is_same_v<V, std::vector<std::pair<float, int32_t>>>) ok &= v.capacity() >= n;
    else ok &= v.size() >= n;
  });
  return ok;
}

bool Weighter::share_scratch(WeighterScratch* scratch) {
  if (!codebook_) return false;
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  if (!scratch) {
    if (s_ != &own_scratch_) {
      own_scratch_.fit(cb, config_);
      s_ = &own_scratch_;
    }
    return true;
  }
  if (!scratch->fits(cb, config_)) return false;
  s_ = scratch;
  own_scratch_ = WeighterScratch{};
  return true;
}

void Weighter::fit_scratch(WeighterScratch& scratch) const {
  if (codebook_) scratch.fit(own_.lsf_order ? own_ : *codebook_, config_);
}

WeighterConfig effective_config(const Codebook& codebook, const WeighterConfig& config) {
  WeighterConfig c = config;
  if (config.model_energy_weight && codebook.fitted_energy_weight >= 0.0) c.energy_weight = codebook.fitted_energy_weight;
  return c;
}

void Weighter::prepare(const Codebook& codebook, const WeighterConfig& config_in) {
  const WeighterConfig config = effective_config(codebook, config_in);
  if (codebook.n_codewords() == 0) throw std::invalid_argument("weighter: empty codebook");
  if (config.max_candidates < 0) throw std::invalid_argument("weighter: max_candidates must be >= 0");
  gammas_ = gamma_grid(config);
  step_is_first_ = gammas_.size() > 1 && std::fabs((gammas_[1] - gammas_[0]) - gammas_[0]) < 1e-12;
  config_ = config;
  own_ = Codebook{};
  codebook_ = &codebook;
  if (!codebook.has_search_layout()) {
    own_ = codebook;
    own_.build_search_layout();
  }
  own_scratch_ = WeighterScratch{};
  own_scratch_.fit(own_.lsf_order ? own_ : codebook, config);  // sized for the layout searched
  s_ = &own_scratch_;
  prev_.assign(static_cast<size_t>(std::max(config.max_candidates, 0)), 0);
  n_prev_ = 0;
  h_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
  w_hat_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
}

// The k nearest of the searched codewords by (distance, index): one pass keeping a max-heap of the
// best k; a codeword enters only if it beats the worst kept one, so after the first k the pass is a
// compare per codeword. Writes s_->cand / s_->cand_d (unordered); returns through res.n_candidates.
int64_t Weighter::select_nearest(const int32_t* subset, int64_t n_search, const float* distance, float d_min, int64_t k) noexcept {
  s_->heap.clear();
  for (int64_t s = 0; s < n_search; ++s) {
    const std::pair<float, int32_t> e{distance[s], subset ? subset[s] : static_cast<int32_t>(s)};
    if (static_cast<int64_t>(s_->heap.size()) < k) {
      s_->heap.push_back(e);
      if (static_cast<int64_t>(s_->heap.size()) == k) std::make_heap(s_->heap.begin(), s_->heap.end());
    } else if (e < s_->heap.front()) {
      std::pop_heap(s_->heap.begin(), s_->heap.end());
      s_->heap.back() = e;
      std::push_heap(s_->heap.begin(), s_->heap.end());
    }
  }
  for (size_t c = 0; c < s_->heap.size(); ++c) {
    s_->cand[c] = s_->heap[c].second;
    s_->cand_d[c] = static_cast<double>(s_->heap[c].first) - d_min;
  }
  return static_cast<int64_t>(s_->heap.size());
}

// The k nearest of all codewords by (distance, index), from the blocked pass, in units of eight
// positions (a block of 8, or half a block of 16: the pass gives each half's minimum, so the scan
// below costs the same for both). T = the k-th smallest unit minimum: at least k units hold a
// codeword within T, so at least k codewords lie within T, and every codeword within T is in a unit
// whose minimum is within T. Collecting those blocks'
// codewords with d <= T and selecting their k smallest gives exactly the k a full sort would give, at
// the cost of a histogram over n/8 block minima and a scan of about k blocks; the final selection
// is a second histogram over the collected few hundred and a partial sort of one bin.
int64_t Weighter::select_nearest_blocked(int64_t n, const int32_t* order, const float* distance, const float* block_min,
                                         float d_min, int64_t k) noexcept {
  constexpr int64_t kB = 8;  // the unit
  const int64_t n_blocks = (n + kB - 1) / kB;
  float threshold = std::numeric_limits<float>::infinity();
  if (n_blocks > k) {
    // T: the upper edge of the histogram bin (from d_min) holding the k-th smallest block minimum
    // (>= it, so the guarantee holds).
    std::fill_n(s_->hist.begin(), kHistBins, 0u);
    const uint32_t lo_top = hist_top(d_min);
    for (int64_t b = 0; b < n_blocks; ++b) ++s_->hist[hist_bin(block_min[b], lo_top)];
    threshold = kth_bin_edge(s_->hist.data(), lo_top, k);
  }
  // Collected as 64-bit keys (distance bits, index): non-negative floats order as their bits, so
  // integer order is (distance, index) order.
  // Branch-free (which blocks and codewords pass is data, not a pattern a predictor learns): every
  // candidate is written, and the count advances only for those within T (and not padding).
  int64_t n_sel = 0;
  for (int64_t b = 0; b < n_blocks; ++b) {
    s_->sel[n_sel] = static_cast<int32_t>(b);
    n_sel += block_min[b] <= threshold;
  }
  size_t n_keys = 0;
  for (int64_t s = 0; s < n_sel; ++s) {
    const int64_t i0 = static_cast<int64_t>(s_->sel[s]) * kB;
    for (int64_t i = i0; i < i0 + kB; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &distance[i], 4);
      s_->keys[n_keys] = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(order[i]);  // codeword index
      n_keys += static_cast<size_t>((distance[i] <= threshold) & (i < n));
    }
  }
  collected_ += static_cast<int64_t>(n_keys);
  k = std::min<int64_t>(k, static_cast<int64_t>(n_keys));  // fewer only if distances were not finite
  if (static_cast<int64_t>(n_keys) > k && k > 0)
    k_smallest_keys(s_->keys.data(), n_keys, k, s_->hist.data(), s_->edge.data(), s_->edge.size());
  // In the bounded search's order (up to kMaxHeapCandidates by (distance, index), then to
  // kMaxBoundedCandidates by index): the softmax's sums then run in the same order either way
  // (bit-identical output).
  if (k <= kMaxHeapCandidates) std::sort(s_->keys.begin(), s_->keys.begin() + k);
  else if (k <= kMaxBoundedCandidates) sort_codeword_keys(k);
  keys_to_candidates(s_->keys.data(), k, d_min, s_->cand.data(), s_->cand_d.data());
  return k;  // fewer than asked when distances were not finite
}

double loudest_db(const std::vector<double>& e) {
  double m = -100.0;
  for (double v : e) m = std::max(m, v);
  return m;
}

bool Weighter::uses_energy() const {
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  return cb.has_energy() && config_.energy_weight > 0.0;
}

// The scratch's bitmap covers every codebook it was fitted for (empty when no config asks K > 64).
void Weighter::sort_codeword_keys(int64_t k) noexcept {
  sort_by_codeword(s_->keys.data(), k, s_->edge.data(), s_->rank_bits.data(), s_->rank_base.data(), s_->rank_bits.size());
}

// The bounded search's probe: every block holding one of the previous frame's nearest or its
// successor (the next codeword of its segment: speech moves on; up to kMaxHeapCandidates only: past
// it the nearest alone make the probe large enough, and the successors only add blocks), listed in s_->probe and marked in s_->probe_mark (cleared by the caller). None
// before a frame that selected max_candidates.
int64_t Weighter::probe_blocks(const Codebook& cb) noexcept {
  const int64_t n = cb.n_codewords();
  int64_t n_probe = 0;
  if (n_prev_ < config_.max_candidates) return 0;
  const int shift = cb.block_shift();  // a shift, not a division by the run-time block
  auto add = [&](int32_t codeword) {  // branch-free: whether a block is new is data (it mispredicted)
    const int32_t b = cb.search_pos[codeword] >> shift;
    uint8_t& byte = s_->probe_mark[static_cast<size_t>(b) >> 3];
    const uint8_t bit = static_cast<uint8_t>(1u << (b & 7));
    s_->probe[n_probe] = b;
    n_probe += (byte & bit) == 0;
    byte |= bit;
  };
  for (int64_t c = 0; c < n_prev_; ++c) {
    add(prev_[c]);
    if (prev_[c] + 1 < n && config_.max_candidates <= kMaxHeapCandidates) add(prev_[c] + 1);
  }
  return n_probe;
}

// Eq. 5's inputs for one frame: h_k (kept in h_ for Eq. 7), and w and h as floats for the search, with
// the energy term as one more dimension. Returns the search's dimensions D.
int Weighter::query(const Codebook& cb, const double* lsf, double energy_norm, float* wf, float* hf) noexcept {
  const int order = cb.lsf_order;
  dsp::lsf_weights(lsf, order, h_.data());  // Eq. 5 h_k from the incoming frame
  const float* a = cb.has_lsf_weights() ? cb.lsf_weight.data() : nullptr;
  double h_mean = 0.0;  // of the unweighted h: the energy term's scale
  for (int k = 0; k < order; ++k) {
    h_mean += h_[k] / order;
    if (a) h_[k] *= a[k];  // a_k folded into h_k: the search and Eq. 7 see a_k h_k
    hf[k] = static_cast<float>(h_[k]);
    wf[k] = static_cast<float>(lsf[k]);
  }
  // The energy term as one more dimension of the search: weight beta * mean_k(h_k) on |e_t - e_i|
  // (weight 0 when off: a codebook with energy then searches its LSFs alone).
  const bool energy = cb.has_energy() && config_.energy_weight > 0.0 && std::isfinite(energy_norm);
  const int D = cb.search_dims();
  if (D > order) {
    hf[order] = energy ? static_cast<float>(config_.energy_weight * h_mean) : 0.0f;
    wf[order] = energy ? static_cast<float>(energy_norm) : 0.0f;
  }
  return D;
}

bool Weighter::full_pass() const noexcept {
  if (!codebook_) return false;
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  const bool select = config_.max_candidates > 0 && cb.n_codewords() > config_.max_candidates;
  return !(select && config_.bounded_search && config_.max_candidates <= kMaxBoundedCandidates);
}

WeighterResult Weighter::process(const double* lsf, double energy_norm, const int32_t* subset, int64_t n_subset,
                                 double* pcs) noexcept {
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  const int order = cb.lsf_order, n_pcs = cb.n_pcs;
  const float* L = cb.lsf_rad.data();
  const int64_t n_search = subset ? n_subset : cb.n_codewords();
  WeighterResult res;
  for (int k = 0; k < n_pcs; ++k) pcs[k] = 0.0;
  if (n_search <= 0) return res;

  float hf[dsp::kMaxLpcOrder + 1], wf[dsp::kMaxLpcOrder + 1];
  const int D = query(cb, lsf, energy_norm, wf, hf);
  const bool energy = cb.has_energy() && config_.energy_weight > 0.0 && std::isfinite(energy_norm);
  // Eq. 5: d_i = sum_k h_k |w_k - L_ik| (+ the energy term)
  float d_min = FLT_MAX;
  int64_t n_bounded = -1;  // the bounded search's selection (sorted), when it ran
  int64_t n_kept = 0;
  if (!subset) {
    const int64_t n_blocks = cb.n_blocks();
    // Bounded up to K = 256 (bench_kernels BM_WeighterOptimised: below the full pass), unless off.
    if (!full_pass()) {
      const int64_t n_probe = probe_blocks(cb);
      CellQuery cells;
      make_cell_query(cb, wf, hf, &cells);
      const BoundedSearch search{s_->probe.data(), n_probe,  s_->probe_mark.data(),    s_->keys.data(),
                                 s_->group_lb.data(),    s_->group_order.data(), s_->distance.data(), &cells,
                                 s_->hist.data(),        s_->edge.data(),       s_->edge.size()};
      int64_t offered = 0;
      n_bounded = cb.block == 16 ? bounded_nearest16(cb, wf, hf, config_.max_candidates, search, &n_kept, &offered)
                                 : bounded_nearest8(cb, wf, hf, config_.max_candidates, search, &n_kept, &offered);
      for (int64_t s = 0; s < n_probe; ++s) s_->probe_mark[static_cast<size_t>(s_->probe[s]) >> 3] = 0;
      collected_ += offered;
      if (n_bounded > kMaxHeapCandidates) {
        uint64_t nearest = s_->keys[0];
        for (int64_t c = 1; c < n_bounded; ++c) nearest = std::min(nearest, s_->keys[c]);
        d_min = std::min(key_distance(nearest), FLT_MAX);
        sort_codeword_keys(n_bounded);
      } else if (n_bounded > 0) {
        d_min = std::min(key_distance(s_->keys[0]), FLT_MAX);
      }
      keys_to_candidates(s_->keys.data(), n_bounded, d_min, s_->cand.data(), s_->cand_d.data());
    } else {
      n_kept = n_blocks;
      d_min = cb.block == 16 ? all_distances16(cb.lsf_blocked.data(), n_blocks, D, wf, hf, s_->distance.data(), s_->block_min.data())
                             : all_distances8(cb.lsf_blocked.data(), n_blocks, D, wf, hf, s_->distance.data(), s_->block_min.data());
    }
    searched_blocks_ += n_blocks;
    kept_blocks_ += n_kept;
  } else {
    const float* E = cb.energy.data();
    for (int64_t s = 0; s < n_search; ++s) {
      const float* li = L + static_cast<int64_t>(subset[s]) * order;
      float d = 0.0f;
      for (int k = 0; k < order; ++k) d += hf[k] * std::fabs(wf[k] - li[k]);
      if (energy) d += hf[order] * std::fabs(wf[order] - E[subset[s]]);
      s_->distance[s] = d;
      d_min = std::min(d_min, d);
    }
  }
  res.min_distance = d_min;
  return finish(cb, lsf, subset, n_search, n_bounded, s_->distance.data(), s_->block_min.data(), res, pcs);
}


}  // namespace speechface::models
