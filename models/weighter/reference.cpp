// The weigher by the paper's equations, plainly (reference_weigh, weighter.h): every codeword, in
// double, no search, no selection tricks. The tests hold the optimised Weighter to it.
//
//   Eq. 5   d_i = sum_k h_k |w_k - L_ik|,  h_k = 1 / min(|w_k - w_{k-1}|, |w_k - w_{k+1}|)
//           (+ beta mean_k(h_k) |e_t - e_i| with the energy term, when the codebook has energies;
//           h_k times the model's a_k when it has them, beta its fitted one, the mean of the plain h)
//   Eq. 6   v_i = exp(-gamma d_i) / sum_l exp(-gamma d_l)
//   Eq. 7   gamma* = argmin over the grid of D(w, sum_i v_i L_i)   (D: Eq. 5's distance)
//   Eq. 8   p = sum_i v_i(gamma*) F_i
#include <cmath>
#include <stdexcept>

#include "kernels.h"
#include "softmax.h"

namespace speechface::models {

using namespace detail;

WeighterResult reference_weigh(const Codebook& cb, const WeighterConfig& config_in, const double* w,
                               const int32_t* codewords, int64_t n_codewords, double* pcs, double energy_norm) {
  const WeighterConfig config = effective_config(cb, config_in);
  const int P = cb.lsf_order, K = cb.n_pcs;
  const int64_t N = codewords ? n_codewords : cb.n_codewords();
  auto lsf = [&](int64_t s, int k) { return static_cast<double>(cb.lsf_rad[(codewords ? codewords[s] : s) * P + k]); };
  auto pc = [&](int64_t s, int k) { return static_cast<double>(cb.pcs[(codewords ? codewords[s] : s) * K + k]); };
  std::vector<double> h(P), d(N);
  dsp::lsf_weights(w, P, h.data());
  const bool energy = cb.has_energy() && config.energy_weight > 0.0 && std::isfinite(energy_norm);
  double h_mean = 0.0;
  for (int k = 0; k < P; ++k) h_mean += h[k] / P;
  if (cb.has_lsf_weights())
    for (int k = 0; k < P; ++k) h[k] *= cb.lsf_weight[k];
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
