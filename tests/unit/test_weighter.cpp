// The Eq. 5-8 weighter against a plain double-precision transcription of the equations.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dsp/analysis.h"
#include "models/weighter.h"

using namespace speechface;

namespace {
constexpr double kPi = 3.14159265358979323846;

models::Codebook random_codebook(int n, int order, int n_pcs, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, kPi);
  std::normal_distribution<double> g;
  models::Codebook cb;
  cb.lsf_order = order;
  cb.n_pcs = n_pcs;
  for (int i = 0; i < n; ++i) {
    std::vector<double> l(order);
    for (double& v : l) v = u(rng);
    dsp::enforce_lsf_order(l.data(), order, 0.01);
    for (double v : l) cb.lsf_rad.push_back(static_cast<float>(v));
    for (int k = 0; k < n_pcs; ++k) cb.pcs.push_back(static_cast<float>(g(rng)));
    cb.segment_of.push_back(i / 5);
  }
  return cb;
}

// Plain transcription: Eq. 5 distances, Eq. 6 weights, Eq. 7 criterion over the grid, Eq. 8.
std::vector<double> reference(const models::Codebook& cb, const std::vector<double>& w, double* gamma_out,
                              double* err_out) {
  const int P = cb.lsf_order, K = cb.n_pcs;
  const int64_t N = cb.n_codewords();
  std::vector<double> h(P);
  for (int k = 0; k < P; ++k) {
    const double lo = k == 0 ? w[0] : w[k] - w[k - 1];
    const double hi = k == P - 1 ? kPi - w[k] : w[k + 1] - w[k];
    h[k] = 1.0 / std::min(lo, hi);
  }
  std::vector<double> d(N);
  for (int64_t i = 0; i < N; ++i) {
    d[i] = 0;
    for (int k = 0; k < P; ++k) d[i] += h[k] * std::fabs(w[k] - static_cast<double>(static_cast<float>(cb.lsf_rad[i * P + k])));
  }
  double best = 1e300, best_g = 0;
  for (int gi = 1; gi <= 10; ++gi) {
    const double g = 0.2 * gi;
    double z = 0;
    std::vector<double> wh(P, 0.0);
    for (int64_t i = 0; i < N; ++i) z += std::exp(-g * d[i]);
    for (int64_t i = 0; i < N; ++i)
      for (int k = 0; k < P; ++k) wh[k] += std::exp(-g * d[i]) / z * cb.lsf_rad[i * P + k];
    double e = 0;
    for (int k = 0; k < P; ++k) e += h[k] * std::fabs(w[k] - wh[k]);
    if (e < best) { best = e; best_g = g; }
  }
  *gamma_out = best_g;
  *err_out = best;
  std::vector<double> p(K, 0.0);
  double z = 0;
  for (int64_t i = 0; i < N; ++i) z += std::exp(-best_g * d[i]);
  for (int64_t i = 0; i < N; ++i)
    for (int k = 0; k < K; ++k) p[k] += std::exp(-best_g * d[i]) / z * cb.pcs[i * K + k];
  return p;
}
}  // namespace

TEST(Weighter, MatchesPlainEquationsAndPruningIsExact) {
  std::mt19937 rng(1);
  const int order = 16, n_pcs = 6;
  const auto cb = random_codebook(300, order, n_pcs, rng);
  models::Weighter exact, pruned;
  models::WeighterConfig no_prune;
  no_prune.prune_nats = 0.0;
  exact.prepare(cb, no_prune);
  pruned.prepare(cb, models::WeighterConfig{});
  std::uniform_real_distribution<double> u(0.0, kPi);
  for (int trial = 0; trial < 40; ++trial) {
    // Query near a codeword (as speech is) so the softmax is peaked and pruning bites.
    std::vector<double> w(order);
    const int base = trial * 7 % 300;
    std::normal_distribution<double> jitter(0.0, 0.02 + 0.01 * (trial % 4));
    for (int k = 0; k < order; ++k) w[k] = cb.lsf_rad[base * order + k] + jitter(rng);
    dsp::enforce_lsf_order(w.data(), order, 0.005);
    double g_ref, e_ref;
    const auto p_ref = reference(cb, w, &g_ref, &e_ref);
    std::vector<double> p1(n_pcs), p2(n_pcs);
    const auto r1 = exact.process(w.data(), nullptr, 0, p1.data());
    const auto r2 = pruned.process(w.data(), nullptr, 0, p2.data());
    // Eq. 7's minimum agrees; float distances may flip a near-tie between two grid gammas.
    EXPECT_NEAR(r1.lsf_error, e_ref, 1e-5 * e_ref) << "trial " << trial;
    EXPECT_EQ(r1.gamma, r2.gamma);
    for (int k = 0; k < n_pcs; ++k) {
      if (std::fabs(r1.gamma - g_ref) < 1e-9) EXPECT_NEAR(p1[k], p_ref[k], 1e-5) << "trial " << trial;
      EXPECT_NEAR(p2[k], p1[k], 1e-12) << "pruned to " << r2.n_candidates;
    }
  }
}

TEST(Weighter, SubsetSearchUsesOnlyThoseCodewords) {
  std::mt19937 rng(2);
  const auto cb = random_codebook(50, 10, 3, rng);
  models::Weighter w;
  w.prepare(cb, {});
  std::vector<double> q(10);
  for (int k = 0; k < 10; ++k) q[k] = cb.lsf_rad[k];
  const int32_t only[1] = {17};
  std::vector<double> p(3);
  w.process(q.data(), only, 1, p.data());
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(p[k], cb.pcs[17 * 3 + k], 1e-6);  // one codeword: weight 1
}

TEST(Weighter, ExactMatchDominatesAtLargeGamma) {
  // Two codewords; the query equals the first: Eq. 7 picks the largest gamma (closest w^).
  models::Codebook cb;
  cb.lsf_order = 2;
  cb.n_pcs = 1;
  cb.lsf_rad = {1.0f, 2.0f, 1.3f, 2.3f};
  cb.pcs = {10.0f, 20.0f};
  cb.segment_of = {0, 0};
  models::Weighter w;
  w.prepare(cb, {});
  const double q[2] = {1.0, 2.0};
  double p;
  const auto r = w.process(q, nullptr, 0, &p);
  EXPECT_NEAR(r.gamma, 2.0, 1e-12);
  // h_1 = 1/min(1, 1) = 1, h_2 = 1/min(1, pi - 2) = 1; d_2 = 0.3 + 0.3
  const double d2 = 0.6;
  const double v2 = std::exp(-2.0 * d2) / (1.0 + std::exp(-2.0 * d2));
  EXPECT_NEAR(p, 10.0 * (1 - v2) + 20.0 * v2, 1e-5);
}
