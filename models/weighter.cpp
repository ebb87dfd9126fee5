#include "weighter.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "dsp/analysis.h"

namespace speechface::models {
namespace {
constexpr int kB = Codebook::kBlock;
// GCC: one build for x86-64-v3 (AVX2 + FMA), one for plain x86-64, picked at load time by what the
// CPU supports. Other compilers (clang for the fuzz build) and ThreadSanitizer builds (TSan cannot run
// an ifunc resolver before it is initialised): the plain one.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_THREAD__)
#define SF_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define SF_SIMD_CLONES
#endif
constexpr int64_t kChunk = 256;  // candidates per gamma-search chunk
constexpr size_t kEdgeKeys = 4096;  // selection scratch: keys of the histogram bin holding the k-th

// One SIMD register of kB floats / ints (GCC vector extensions: AVX in the x86-64-v3 clone, two SSE
// registers in the default one).
typedef float v8f __attribute__((vector_size(4 * kB)));
typedef int32_t v8i __attribute__((vector_size(4 * kB)));
static_assert(kB == 8, "the SIMD distance pass assumes 8 codewords per block");

// Eq. 5 over the blocked layout, one codeword per lane: d_i = sum_k h_k |w_k - L_ik|.
// out: d[0 .. n_blocks * kB - 1], block_min[0 .. n_blocks - 1] (each block's smallest); returns the
// smallest distance. Real-time safe. Built twice, for
// x86-64-v3 (AVX2 + FMA) and for plain x86-64, and picked at load time by what the CPU supports.
SF_SIMD_CLONES
float blocked_distances(const float* blocked, int64_t n_blocks, int order, const float* w, const float* h,
                        float* d, float* block_min) noexcept {
  const v8i abs_mask = v8i{} + 0x7fffffff;
  v8f lane_min = v8f{} + FLT_MAX;
  auto finish_block = [&](int64_t b, v8f acc) {
    std::memcpy(d + b * kB, &acc, sizeof acc);
    lane_min = acc < lane_min ? acc : lane_min;
    float bm = acc[0];
    for (int j = 1; j < kB; ++j) bm = acc[j] < bm ? acc[j] : bm;
    block_min[b] = bm;
  };
  auto term = [&](const float* p, int k) {
    v8f l;
    std::memcpy(&l, p + k * kB, sizeof l);
    const v8f diff = w[k] - l;
    return h[k] * reinterpret_cast<v8f>(reinterpret_cast<v8i>(diff) & abs_mask);
  };
  int64_t b = 0;
  // Four blocks at a time: four independent accumulation chains hide the add latency.
  for (; b + 4 <= n_blocks; b += 4) {
    const float* p0 = blocked + b * order * kB;
    const float* p1 = p0 + order * kB;
    const float* p2 = p1 + order * kB;
    const float* p3 = p2 + order * kB;
    v8f a0{}, a1{}, a2{}, a3{};
    for (int k = 0; k < order; ++k) {
      a0 += term(p0, k);
      a1 += term(p1, k);
      a2 += term(p2, k);
      a3 += term(p3, k);
    }
    finish_block(b, a0);
    finish_block(b + 1, a1);
    finish_block(b + 2, a2);
    finish_block(b + 3, a3);
  }
  for (; b < n_blocks; ++b) {
    const float* p = blocked + b * order * kB;
    v8f acc{};
    for (int k = 0; k < order; ++k) acc += term(p, k);
    finish_block(b, acc);
  }
  float m = FLT_MAX;
  for (int j = 0; j < kB; ++j) m = std::min(m, lane_min[j]);
  return m;
}

// For each of n_g gammas: out[g][k] += sum_c v[g][c] row_c[k], wsum[g] += sum_c v[g][c], over m
// candidates (v rows of stride v_stride, candidate rows of `order` values). Order 20 (the default):
// one gamma at a time with its 20 sums held in registers (measured 20 % faster); a fixed order of 16
// measured slower than the generic loop, so other orders use the generic loop. Real-time safe;
// cloned like the above.
template <int ORDER>
inline void weighted_sums_fixed(const double* v, int n_g, int64_t v_stride, int64_t m, const double* lsf,
                                double* out, double* wsum) noexcept {
  for (int g = 0; g < n_g; ++g) {
    const double* vg = v + g * v_stride;
    double acc[ORDER] = {};
    double ws = 0.0;
    for (int64_t c = 0; c < m; ++c) {
      const double x = vg[c];
      const double* lc = lsf + c * ORDER;
      ws += x;
      for (int k = 0; k < ORDER; ++k) acc[k] += x * lc[k];
    }
    for (int k = 0; k < ORDER; ++k) out[g * ORDER + k] += acc[k];
    wsum[g] += ws;
  }
}

SF_SIMD_CLONES
void weighted_sums(const double* v, int n_g, int64_t v_stride, int64_t m, const double* lsf, int order, double* out,
                   double* wsum) noexcept {
  if (order == 20) return weighted_sums_fixed<20>(v, n_g, v_stride, m, lsf, out, wsum);
  for (int64_t c = 0; c < m; ++c) {
    const double* lc = lsf + c * order;
    for (int g = 0; g < n_g; ++g) {
      const double vg = v[g * v_stride + c];
      double* o = out + g * order;
      for (int k = 0; k < order; ++k) o[k] += vg * lc[k];
      wsum[g] += vg;
    }
  }
}

std::vector<double> gamma_grid(const WeighterConfig& c) {
  if (!(c.gamma_min > 0.0) || c.gamma_max < c.gamma_min || !(c.gamma_step > 0.0))
    throw std::invalid_argument("weighter: gamma grid must satisfy 0 < min <= max, step > 0");
  std::vector<double> g;
  for (int i = 0; c.gamma_min + i * c.gamma_step <= c.gamma_max + 1e-9; ++i) g.push_back(c.gamma_min + i * c.gamma_step);
  return g;
}
}  // namespace

void Codebook::build_search_layout() {
  const int64_t n = n_codewords(), n_blocks = (n + kBlock - 1) / kBlock;
  const int D = search_dims();
  lsf_blocked.assign(static_cast<size_t>(n_blocks * kBlock * D), kPadLsfRad);
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < lsf_order; ++k)
      lsf_blocked[static_cast<size_t>(((i / kBlock) * D + k) * kBlock + i % kBlock)] = lsf_rad[i * lsf_order + k];
    if (has_energy()) lsf_blocked[static_cast<size_t>(((i / kBlock) * D + lsf_order) * kBlock + i % kBlock)] = energy[i];
  }
}

void Weighter::prepare(const Codebook& codebook, const WeighterConfig& config) {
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
  const auto n = static_cast<size_t>(codebook.n_codewords());
  const size_t n_padded = (n + kB - 1) / kB * kB;
  distance_.assign(n_padded, 0.0f);
  cand_.assign(n, 0);
  cand_d_.assign(n, 0.0);
  chunk_lsf_.assign(static_cast<size_t>(kChunk * codebook.lsf_order), 0.0);
  chunk_v_.assign(gammas_.size() * kChunk, 0.0);
  g_lsf_sum_.assign(gammas_.size() * codebook.lsf_order, 0.0);
  g_wsum_.assign(gammas_.size(), 0.0);
  heap_.clear();
  heap_.reserve(n);
  block_min_.assign(n_padded / kB, 0.0f);
  hist_.assign(1024, 0u);
  keys_.assign(n_padded + kB, 0u);
  edge_.assign(std::min<size_t>(n_padded + kB, kEdgeKeys), 0u);
  sel_.assign(n_padded / kB + 1, 0);
  h_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
  w_hat_.assign(static_cast<size_t>(codebook.lsf_order), 0.0);
  prev_pcs_.assign(static_cast<size_t>(codebook.n_pcs), 0.0);
  have_prev_ = false;
}

// The k nearest of the searched codewords by (distance, index): one pass keeping a max-heap of the
// best k; a codeword enters only if it beats the worst kept one, so after the first k the pass is a
// compare per codeword. Writes cand_ / cand_d_ (unordered); returns through res.n_candidates.
int64_t Weighter::select_nearest(const int32_t* subset, int64_t n_search, float d_min, int64_t k) noexcept {
  heap_.clear();
  for (int64_t s = 0; s < n_search; ++s) {
    const std::pair<float, int32_t> e{distance_[s], subset ? subset[s] : static_cast<int32_t>(s)};
    if (static_cast<int64_t>(heap_.size()) < k) {
      heap_.push_back(e);
      if (static_cast<int64_t>(heap_.size()) == k) std::make_heap(heap_.begin(), heap_.end());
    } else if (e < heap_.front()) {
      std::pop_heap(heap_.begin(), heap_.end());
      heap_.back() = e;
      std::push_heap(heap_.begin(), heap_.end());
    }
  }
  for (size_t c = 0; c < heap_.size(); ++c) {
    cand_[c] = heap_[c].second;
    cand_d_[c] = static_cast<double>(heap_[c].first) - d_min;
  }
  return static_cast<int64_t>(heap_.size());
}

// The k nearest of all codewords by (distance, index), from the blocked pass. T = the k-th smallest
// block minimum: at least k blocks hold a codeword within T, so at least k codewords lie within T,
// and every codeword within T is in a block whose minimum is within T. Collecting those blocks'
// codewords with d <= T and selecting their k smallest gives exactly the k a full sort would give, at
// the cost of a histogram over n/8 block minima and a scan of about k blocks; the final selection
// is a second histogram over the collected few hundred and a partial sort of one bin.
int64_t Weighter::select_nearest_blocked(int64_t n, float d_min, int64_t k) noexcept {
  const int64_t n_blocks = (n + kB - 1) / kB;
  float threshold = std::numeric_limits<float>::infinity();
  if (n_blocks > k) {
    // T: the upper edge of the histogram bin holding the k-th smallest block minimum (>= it, so the
    // guarantee holds). Non-negative floats order as their bit patterns; bins are the top 16 bits
    // (8 of exponent, 7 of mantissa: 0.8 % wide) counted from d_min's, the last one open-ended.
    std::fill(hist_.begin(), hist_.end(), 0u);
    uint32_t lo;
    std::memcpy(&lo, &d_min, 4);
    lo >>= 16;
    const uint32_t last = static_cast<uint32_t>(hist_.size()) - 1;
    for (int64_t b = 0; b < n_blocks; ++b) {
      uint32_t bits;
      std::memcpy(&bits, &block_min_[b], 4);
      ++hist_[std::min((bits >> 16) - lo, last)];
    }
    int64_t seen = 0;
    uint32_t bin = 0;
    for (; bin < last; ++bin) {
      seen += hist_[bin];
      if (seen >= k) break;
    }
    if (bin < last) {
      const uint32_t edge = ((lo + bin + 1) << 16) - 1;  // largest float in that bin
      std::memcpy(&threshold, &edge, 4);
    }
  }
  // Collected as 64-bit keys (distance bits, index): non-negative floats order as their bits, so
  // integer order is (distance, index) order.
  // Branch-free (which blocks and codewords pass is data, not a pattern a predictor learns): every
  // candidate is written, and the count advances only for those within T (and not padding).
  int64_t n_sel = 0;
  for (int64_t b = 0; b < n_blocks; ++b) {
    sel_[n_sel] = static_cast<int32_t>(b);
    n_sel += block_min_[b] <= threshold;
  }
  size_t n_keys = 0;
  for (int64_t s = 0; s < n_sel; ++s) {
    const int64_t i0 = static_cast<int64_t>(sel_[s]) * kB;
    for (int64_t i = i0; i < i0 + kB; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &distance_[i], 4);
      keys_[n_keys] = (static_cast<uint64_t>(bits) << 32) | static_cast<uint32_t>(i);
      n_keys += static_cast<size_t>((distance_[i] <= threshold) & (i < n));
    }
  }
  collected_ += static_cast<int64_t>(n_keys);
  k = std::min<int64_t>(k, static_cast<int64_t>(n_keys));  // fewer only if distances were not finite
  if (static_cast<int64_t>(n_keys) > k && k > 0) {
    // The k smallest keys: a histogram of the collected distances' bits (1024 bins spanning
    // [d_min, largest collected]) finds the bin holding the k-th; keys below it are in, keys above it
    // out, and only that bin's few are partially sorted.
    uint32_t lo_bits, hi_bits = 0;
    std::memcpy(&lo_bits, &d_min, 4);
    for (size_t j = 0; j < n_keys; ++j) hi_bits = std::max(hi_bits, static_cast<uint32_t>(keys_[j] >> 32));
    int shift = 0;
    while (((hi_bits - lo_bits) >> shift) >= hist_.size()) ++shift;
    std::fill(hist_.begin(), hist_.end(), 0u);
    for (size_t j = 0; j < n_keys; ++j) ++hist_[(static_cast<uint32_t>(keys_[j] >> 32) - lo_bits) >> shift];
    int64_t below = 0;
    uint32_t bin = 0;
    while (below + hist_[bin] < k) below += hist_[bin++];
    if (hist_[bin] + kB <= edge_.size()) {
      // Branch-free split: keys in bins < bin to the front (in place), that bin's keys aside.
      size_t n_front = 0, n_edge = 0;
      uint64_t* edge = edge_.data();
      for (size_t j = 0; j < n_keys; ++j) {
        const uint64_t key = keys_[j];
        const uint32_t kb = (static_cast<uint32_t>(key >> 32) - lo_bits) >> shift;
        keys_[n_front] = key;
        n_front += kb < bin;
        edge[n_edge] = key;
        n_edge += kb == bin;
      }
      std::nth_element(edge, edge + (k - below - 1), edge + n_edge);
      std::copy(edge, edge + (k - below), keys_.begin() + below);
    } else {  // an edge bin too crowded for the scratch (mass ties): partial sort of everything
      std::nth_element(keys_.begin(), keys_.begin() + (k - 1), keys_.begin() + static_cast<int64_t>(n_keys));
    }
  }
  for (int64_t c = 0; c < k; ++c) {
    const uint32_t bits = static_cast<uint32_t>(keys_[c] >> 32);
    float dist;
    std::memcpy(&dist, &bits, 4);
    cand_[c] = static_cast<int32_t>(keys_[c] & 0xffffffffu);
    cand_d_[c] = static_cast<double>(dist) - d_min;
  }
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

WeighterResult Weighter::process(const double* lsf, double energy_norm, const int32_t* subset, int64_t n_subset,
                                 double* pcs) noexcept {
  const Codebook& cb = own_.lsf_order ? own_ : *codebook_;
  const int order = cb.lsf_order, n_pcs = cb.n_pcs;
  const float* L = cb.lsf_rad.data();
  const int64_t n_search = subset ? n_subset : cb.n_codewords();
  WeighterResult res;
  for (int k = 0; k < n_pcs; ++k) pcs[k] = 0.0;
  if (n_search <= 0) return res;

  dsp::lsf_weights(lsf, order, h_.data());  // Eq. 5 h_k from the incoming frame
  float hf[dsp::kMaxLpcOrder + 1], wf[dsp::kMaxLpcOrder + 1];
  double h_mean = 0.0;
  for (int k = 0; k < order; ++k) {
    hf[k] = static_cast<float>(h_[k]);
    wf[k] = static_cast<float>(lsf[k]);
    h_mean += h_[k] / order;
  }
  // The energy term as one more dimension of the search: weight beta * mean_k(h_k) on |e_t - e_i|
  // (weight 0 when off: a codebook with energy then searches its LSFs alone).
  const bool energy = cb.has_energy() && config_.energy_weight > 0.0 && std::isfinite(energy_norm);
  const int D = cb.search_dims();
  if (D > order) {
    hf[order] = energy ? static_cast<float>(config_.energy_weight * h_mean) : 0.0f;
    wf[order] = energy ? static_cast<float>(energy_norm) : 0.0f;
  }
  // Eq. 5: d_i = sum_k h_k |w_k - L_ik| (+ the energy term)
  float d_min = FLT_MAX;
  if (!subset) {
    const int64_t n_blocks = (n_search + kB - 1) / kB;
    d_min = blocked_distances(cb.lsf_blocked.data(), n_blocks, D, wf, hf, distance_.data(), block_min_.data());
  } else {
    const float* E = cb.energy.data();
    for (int64_t s = 0; s < n_search; ++s) {
      const float* li = L + static_cast<int64_t>(subset[s]) * order;
      float d = 0.0f;
      for (int k = 0; k < order; ++k) d += hf[k] * std::fabs(wf[k] - li[k]);
      if (energy) d += hf[order] * std::fabs(wf[order] - E[subset[s]]);
      distance_[s] = d;
      d_min = std::min(d_min, d);
    }
  }
  res.min_distance = d_min;

  // Candidates: the max_candidates nearest, or all; either way within the exact pruning bound.
  const double prune = config_.prune_nats > 0.0 ? config_.prune_nats : std::numeric_limits<double>::infinity();
  const double cutoff = prune / gammas_.front();
  int64_t n_cand = 0;
  if (config_.max_candidates > 0 && n_search > config_.max_candidates) {
    // Only the candidates selected for this frame (fewer than max_candidates when distances were
    // not finite): the rest of cand_ still holds the previous frame's.
    const int64_t n_sel = subset ? select_nearest(subset, n_search, d_min, config_.max_candidates)
                                 : select_nearest_blocked(n_search, d_min, config_.max_candidates);
    for (int64_t c = 0; c < n_sel; ++c) {
      if (cand_d_[c] > cutoff) continue;
      cand_[n_cand] = cand_[c];
      cand_d_[n_cand] = cand_d_[c];
      ++n_cand;
    }
  } else {
    for (int64_t s = 0; s < n_search; ++s) {
      const double dd = static_cast<double>(distance_[s]) - d_min;
      if (dd > cutoff) continue;
      cand_[n_cand] = subset ? subset[s] : static_cast<int32_t>(s);
      cand_d_[n_cand] = dd;
      ++n_cand;
    }
  }
  res.n_candidates = n_cand;
  const float* F = cb.pcs.data();
  if (config_.continuity_weight > 0.0 && have_prev_ && n_cand > 0) {  // experimental continuity term
    double lo = std::numeric_limits<double>::infinity();
    for (int64_t c = 0; c < n_cand; ++c) {
      const float* fi = F + static_cast<int64_t>(cand_[c]) * n_pcs;
      double dp = 0.0;
      for (int k = 0; k < n_pcs; ++k) dp += std::fabs(fi[k] - prev_pcs_[k]);
      cand_d_[c] += config_.continuity_weight * dp;
      lo = std::min(lo, cand_d_[c]);
    }
    for (int64_t c = 0; c < n_cand; ++c) cand_d_[c] -= lo;
  }

  // Eq. 6-7: gamma search on the grid, criterion = Eq. 5 distance between w and w^. For every gamma
  // at once, chunk by chunk of candidates: numerators v_i = exp(-gamma (d_i - d_min)), advanced by
  // exp(-step (d_i - d_min)) from one gamma to the next, 0 where gamma (d_i - d_min) > prune_nats
  // (the exactness bound above); then sum_i v_i L_i and sum_i v_i for each gamma.
  const int n_g = static_cast<int>(gammas_.size());
  const double g_step = n_g > 1 ? gammas_[1] - gammas_[0] : 0.0;
  std::fill(g_lsf_sum_.begin(), g_lsf_sum_.end(), 0.0);
  std::fill(g_wsum_.begin(), g_wsum_.end(), 0.0);
  for (int64_t c0 = 0; c0 < n_cand; c0 += kChunk) {
    const int64_t m = std::min<int64_t>(kChunk, n_cand - c0);
    for (int64_t c = 0; c < m; ++c) {
      const double dd = cand_d_[c0 + c];
      const float* li = L + static_cast<int64_t>(cand_[c0 + c]) * order;
      double* row = &chunk_lsf_[c * order];
      for (int k = 0; k < order; ++k) row[k] = li[k];
      double v = std::exp(-gammas_.front() * dd);
      const double r = step_is_first_ ? v : std::exp(-g_step * dd);
      for (int g = 0; g < n_g; ++g) {
        chunk_v_[g * kChunk + c] = gammas_[g] * dd > prune ? 0.0 : v;  // Eq. 6 numerator, shifted by d_min
        v *= r;
      }
    }
    weighted_sums(chunk_v_.data(), n_g, kChunk, m, chunk_lsf_.data(), order, g_lsf_sum_.data(), g_wsum_.data());
  }
  double best_err = std::numeric_limits<double>::infinity();
  double best_gamma = gammas_.front();
  int best_g = 0;
  for (int g = 0; g < n_g; ++g) {
    double err = 0.0;
    for (int k = 0; k < order; ++k) err += h_[k] * std::fabs(lsf[k] - g_lsf_sum_[g * order + k] / g_wsum_[g]);  // Eq. 7 + Eq. 5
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
  const double* v_best = &chunk_v_[static_cast<size_t>(best_g) * kChunk];
  for (int64_t c = 0; c < n_cand; ++c) {
    const double v = n_cand <= kChunk ? v_best[c] : (best_gamma * cand_d_[c] > prune ? 0.0 : std::exp(-best_gamma * cand_d_[c]));
    const float* fi = F + static_cast<int64_t>(cand_[c]) * n_pcs;
    for (int k = 0; k < n_pcs; ++k) pcs[k] += v * fi[k];
  }
  for (int k = 0; k < n_pcs; ++k) pcs[k] /= g_wsum_[best_g];
  if (config_.continuity_weight > 0.0) {
    for (int k = 0; k < n_pcs; ++k) prev_pcs_[k] = pcs[k];
    have_prev_ = true;
  }
  return res;
}

WeighterResult reference_weigh(const Codebook& cb, const WeighterConfig& config, const double* w,
                               const int32_t* codewords, int64_t n_codewords, double* pcs, double energy_norm) {
  const int P = cb.lsf_order, K = cb.n_pcs;
  const int64_t N = codewords ? n_codewords : cb.n_codewords();
  auto lsf = [&](int64_t s, int k) { return static_cast<double>(cb.lsf_rad[(codewords ? codewords[s] : s) * P + k]); };
  auto pc = [&](int64_t s, int k) { return static_cast<double>(cb.pcs[(codewords ? codewords[s] : s) * K + k]); };
  std::vector<double> h(P), d(N);
  dsp::lsf_weights(w, P, h.data());
  const bool energy = cb.has_energy() && config.energy_weight > 0.0 && std::isfinite(energy_norm);
  double h_mean = 0.0;
  for (int k = 0; k < P; ++k) h_mean += h[k] / P;
  for (int64_t i = 0; i < N; ++i) {  // Eq. 5 (+ beta * mean(h) * |e_t - e_i|)
    d[i] = 0.0;
    for (int k = 0; k < P; ++k) d[i] += h[k] * std::fabs(w[k] - lsf(i, k));
    if (energy) d[i] += config.energy_weight * h_mean * std::fabs(energy_norm - cb.energy[codewords ? codewords[i] : i]);
  }
  WeighterResult res;
  res.n_candidates = N;
  res.min_distance = N ? *std::min_element(d.begin(), d.end()) : 0.0;
  res.lsf_error = std::numeric_limits<double>::infinity();
  for (double g : gamma_grid(config)) {  // Eq. 6-7
    std::vector<double> wh(P, 0.0);
    double z = 0.0;
    for (int64_t i = 0; i < N; ++i) z += std::exp(-g * (d[i] - res.min_distance));
    for (int64_t i = 0; i < N; ++i)
      for (int k = 0; k < P; ++k) wh[k] += std::exp(-g * (d[i] - res.min_distance)) / z * lsf(i, k);
    double e = 0.0;
    for (int k = 0; k < P; ++k) e += h[k] * std::fabs(w[k] - wh[k]);
    if (e < res.lsf_error) {
      res.lsf_error = e;
      res.gamma = g;
    }
  }
  double z = 0.0;  // Eq. 8
  for (int k = 0; k < K; ++k) pcs[k] = 0.0;
  for (int64_t i = 0; i < N; ++i) z += std::exp(-res.gamma * (d[i] - res.min_distance));
  for (int64_t i = 0; i < N; ++i)
    for (int k = 0; k < K; ++k) pcs[k] += std::exp(-res.gamma * (d[i] - res.min_distance)) / z * pc(i, k);
  return res;
}

}  // namespace speechface::models
