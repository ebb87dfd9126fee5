#include "weighter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dsp/analysis.h"

namespace speechface::models {

void Weighter::prepare(const Codebook& codebook, const WeighterConfig& config) {
  if (codebook.n_codewords() == 0) throw std::invalid_argument("weighter: empty codebook");
  if (!(config.gamma_min > 0.0) || config.gamma_max < config.gamma_min || !(config.gamma_step > 0.0))
    throw std::invalid_argument("weighter: gamma grid must satisfy 0 < min <= max, step > 0");
  codebook_ = &codebook;
  config_ = config;
  gammas_.clear();
  for (double g = config.gamma_min; g <= config.gamma_max + 1e-9; g += config.gamma_step) gammas_.push_back(g);
  const auto n = static_cast<size_t>(codebook.n_codewords());
  distance_.resize(n);
  cand_.resize(n);
  cand_d_.resize(n);
  weight_.resize(n);
  h_.resize(codebook.lsf_order);
  w_hat_.resize(codebook.lsf_order);
}

WeighterResult Weighter::process(const double* lsf, const int32_t* subset, int64_t n_subset, double* pcs) noexcept {
  const Codebook& cb = *codebook_;
  const int order = cb.lsf_order, n_pcs = cb.n_pcs;
  const float* L = cb.lsf_rad.data();
  const int64_t n_search = subset ? n_subset : cb.n_codewords();
  WeighterResult res;
  for (int k = 0; k < n_pcs; ++k) pcs[k] = 0.0;
  if (n_search <= 0) return res;

  dsp::lsf_weights(lsf, order, h_.data());  // Eq. 5 h_k from the incoming frame
  float hf[dsp::kMaxLpcOrder], wf[dsp::kMaxLpcOrder];
  for (int k = 0; k < order; ++k) {
    hf[k] = static_cast<float>(h_[k]);
    wf[k] = static_cast<float>(lsf[k]);
  }
  // Eq. 5: d_i = sum_k h_k |w_k - L_ik|
  float d_min = std::numeric_limits<float>::max();
  for (int64_t s = 0; s < n_search; ++s) {
    const int64_t i = subset ? subset[s] : s;
    const float* li = L + i * order;
    float d = 0.0f;
    for (int k = 0; k < order; ++k) d += hf[k] * std::fabs(wf[k] - li[k]);
    distance_[s] = d;
    d_min = std::min(d_min, d);
  }
  res.min_distance = d_min;

  // Candidates: exact pruning bound, then (optionally) the max_candidates nearest.
  const double cutoff = config_.prune_nats > 0.0 ? config_.prune_nats / gammas_.front()
                                                 : std::numeric_limits<double>::infinity();
  int64_t n_cand = 0;
  for (int64_t s = 0; s < n_search; ++s) {
    const double dd = static_cast<double>(distance_[s]) - d_min;
    if (dd <= cutoff) {
      cand_[n_cand] = static_cast<int32_t>(subset ? subset[s] : s);
      cand_d_[n_cand] = dd;
      ++n_cand;
    }
  }
  if (config_.max_candidates > 0 && n_cand > config_.max_candidates) {
    // Partial selection on (distance, index) keeps the result deterministic.
    const int64_t m = config_.max_candidates;
    // Selection by repeated partition over paired arrays: reuse weight_ as scratch for keys.
    for (int64_t s = 0; s < n_cand; ++s) weight_[s] = cand_d_[s];
    std::nth_element(weight_.begin(), weight_.begin() + (m - 1), weight_.begin() + n_cand);
    const double kth = weight_[m - 1];
    int64_t w = 0, n_tie_budget = m;
    for (int64_t s = 0; s < n_cand; ++s) if (cand_d_[s] < kth) --n_tie_budget;
    for (int64_t s = 0; s < n_cand; ++s) {
      if (cand_d_[s] < kth || (cand_d_[s] == kth && n_tie_budget-- > 0)) {
        cand_[w] = cand_[s];
        cand_d_[w] = cand_d_[s];
        ++w;
      }
    }
    n_cand = w;
  }
  res.n_candidates = n_cand;

  // Eq. 6-7: gamma search on the grid, criterion = Eq. 5 distance between w and w^. Per gamma, the
  // codewords with gamma * (d_i - d_min) > prune_nats are skipped (same exactness bound as above).
  double best_err = std::numeric_limits<double>::infinity();
  double best_gamma = gammas_.front();
  const double prune = config_.prune_nats > 0.0 ? config_.prune_nats : std::numeric_limits<double>::infinity();
  for (double gamma : gammas_) {
    const double dd_max = prune / gamma;
    double wsum = 0.0;
    for (int k = 0; k < order; ++k) w_hat_[k] = 0.0;
    for (int64_t c = 0; c < n_cand; ++c) {
      if (cand_d_[c] > dd_max) continue;
      const double v = std::exp(-gamma * cand_d_[c]);  // Eq. 6 numerator, shifted by d_min
      wsum += v;
      const float* li = L + static_cast<int64_t>(cand_[c]) * order;
      for (int k = 0; k < order; ++k) w_hat_[k] += v * li[k];
    }
    double err = 0.0;
    for (int k = 0; k < order; ++k) err += h_[k] * std::fabs(lsf[k] - w_hat_[k] / wsum);  // Eq. 7 + Eq. 5
    if (err < best_err) {
      best_err = err;
      best_gamma = gamma;
    }
  }
  res.gamma = best_gamma;
  res.lsf_error = best_err;

  // Eq. 8: p^ = sum_i v_i F_i
  double wsum = 0.0;
  const float* F = cb.pcs.data();
  const double dd_best = prune / best_gamma;
  for (int64_t c = 0; c < n_cand; ++c) {
    if (cand_d_[c] > dd_best) continue;
    const double v = std::exp(-best_gamma * cand_d_[c]);
    wsum += v;
    const float* fi = F + static_cast<int64_t>(cand_[c]) * n_pcs;
    for (int k = 0; k < n_pcs; ++k) pcs[k] += v * fi[k];
  }
  for (int k = 0; k < n_pcs; ++k) pcs[k] /= wsum;
  return res;
}

}  // namespace speechface::models
