// speechface models: the codebook weighter (Arslan & Talkin Eq. 5-8).
//
// Per frame: Eq. 5 perceptually weighted distance of the incoming LSF vector w to every codeword
// LSF vector L_i; Eq. 6 softmax weights v_i(gamma); gamma chosen from the grid gamma_min..gamma_max
// (step gamma_step) minimising Eq. 5's distance between w and its reconstruction w^ (Eq. 7);
// Eq. 8 PCs p^ = sum v_i F_i with that gamma.
//
// Exact pruning: codewords with gamma_min * (d_i - d_min) > prune_nats have a weight below
// e^-prune_nats of the best one for every gamma on the grid; dropping them changes the result by
// at most n_codewords * e^-prune_nats relative (40 nats: < 1e-12 for a million codewords).
// process() is real-time safe after prepare(): noexcept, no allocation, no locks.
#pragma once

#include <cstdint>
#include <vector>

#include "model.h"

namespace speechface::models {

struct WeighterConfig {
  double gamma_min = 0.2, gamma_max = 2.0, gamma_step = 0.2;  // Eq. 6-7 search grid
  double prune_nats = 40.0;  // exact pruning bound (see above); <= 0 disables it
  int max_candidates = 0;    // > 0: keep only this many nearest codewords (approximate); 0 = exact
};

struct WeighterResult {
  double gamma = 0.0;         // chosen gamma (Eq. 7)
  double lsf_error = 0.0;     // Eq. 5 distance between w and w^ at that gamma
  double min_distance = 0.0;  // Eq. 5 distance to the nearest codeword
  int64_t n_candidates = 0;   // codewords left after pruning
};

class Weighter {
 public:
  void prepare(const Codebook& codebook, const WeighterConfig& config);
  // Real-time safe. in: lsf[0..order-1] (rad); subset: codeword indices to search, or nullptr for all
  // 5L (text-free). out: pcs[0..n_pcs-1] (Eq. 8). Never NaN for finite ordered input.
  WeighterResult process(const double* lsf_rad, const int32_t* subset, int64_t n_subset, double* pcs) noexcept;
  const WeighterConfig& config() const { return config_; }

 private:
  const Codebook* codebook_ = nullptr;
  WeighterConfig config_;
  std::vector<double> gammas_;
  std::vector<float> distance_;   // n_codewords
  std::vector<int32_t> cand_;     // candidate codeword indices
  std::vector<double> cand_d_;    // their distances - d_min
  std::vector<double> weight_;    // softmax weights of candidates
  std::vector<double> h_, w_hat_;
};

}  // namespace speechface::models
