// The Eq. 5-8 weighter against a plain double-precision transcription of the equations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <memory>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "dsp/analysis.h"
#include "io/files.h"
#include "models/weighter/cell_bound.h"
#include "models/model.h"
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

std::vector<double> reference(const models::Codebook& cb, const std::vector<double>& w, double* gamma_out,
                              double* err_out) {
  std::vector<double> p(cb.n_pcs);
  const auto r = models::reference_weigh(cb, {}, w.data(), nullptr, 0, p.data());
  *gamma_out = r.gamma;
  *err_out = r.lsf_error;
  return p;
}

// 1003 codewords, not a whole number of blocks of 8 or 16: 700 random ones, then the first 303 again
// (exact ties).
models::Codebook ties_codebook(int order, std::mt19937& rng) {
  const auto base = random_codebook(700, order, 4, rng);
  models::Codebook ties = base;
  for (int i = 0; i < 303; ++i) {
    ties.lsf_rad.insert(ties.lsf_rad.end(), base.lsf_rad.begin() + i * order, base.lsf_rad.begin() + (i + 1) * order);
    ties.pcs.insert(ties.pcs.end(), base.pcs.begin() + i * base.n_pcs, base.pcs.begin() + (i + 1) * base.n_pcs);
    ties.segment_of.push_back(ties.segment_of.back() + 1);
  }
  return ties;
}

// A query near codeword `base` (as speech frames are), jittered.
std::vector<double> query_near(const models::Codebook& cb, int base, double sd, std::mt19937& rng) {
  const int order = cb.lsf_order;
  std::normal_distribution<double> jitter(0.0, sd);
  std::vector<double> w(order);
  for (int k = 0; k < order; ++k) w[k] = cb.lsf_rad[base * order + k] + jitter(rng);
  dsp::enforce_lsf_order(w.data(), order, 0.005);
  return w;
}

// The weighter's candidates `got` are the K nearest of `all` (every codeword's distance computed in
// double, sorted), less those past the exact pruning bound (prune_nats / gamma_min from the nearest);
// float against double distances may swap a near-tie at the K-th place: one is allowed. Sorts got.
void expect_k_nearest(const std::vector<std::pair<double, int32_t>>& all, std::vector<int32_t>& got, int K,
                      const models::WeighterConfig& cfg, const std::string& what) {
  std::vector<int32_t> want;
  for (int i = 0; i < K; ++i)
    if (all[i].first - all[0].first <= cfg.prune_nats / cfg.gamma_min) want.push_back(all[i].second);
  std::sort(want.begin(), want.end());
  std::sort(got.begin(), got.end());
  std::vector<int32_t> common;
  std::set_intersection(want.begin(), want.end(), got.begin(), got.end(), std::back_inserter(common));
  EXPECT_GE(common.size() + 1, want.size()) << what;
  EXPECT_LE(got.size(), want.size() + 1) << what;
}
}  // namespace

TEST(Weighter, MatchesPlainEquationsAndPruningIsExact) {
  std::mt19937 rng(1);
  const int order = 16, n_pcs = 6;
  const auto cb = random_codebook(300, order, n_pcs, rng);
  models::Weighter exact, pruned;
  models::WeighterConfig no_prune, whole;
  no_prune.prune_nats = 0.0;
  no_prune.max_candidates = 0;
  whole.max_candidates = 0;
  exact.prepare(cb, no_prune);
  pruned.prepare(cb, whole);
  std::uniform_real_distribution<double> u(0.0, kPi);
  int compared = 0;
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
    if (std::fabs(r1.gamma - g_ref) < 1e-9) ++compared;
    for (int k = 0; k < n_pcs; ++k) {
      if (std::fabs(r1.gamma - g_ref) < 1e-9) EXPECT_NEAR(p1[k], p_ref[k], 1e-5) << "trial " << trial;
      EXPECT_NEAR(p2[k], p1[k], 1e-12) << "pruned to " << r2.n_candidates;
    }
  }
  EXPECT_GE(compared, 36) << "the PCs were compared with the reference in too few of the 40 trials (gamma near-ties)";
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

// The blocked SIMD distance pass equals Eq. 5 in double precision, including the padded last block.
TEST(Weighter, BlockedDistancesMatchEq5) {
  std::mt19937 rng(3);
  const int order = 20;
  auto cb = random_codebook(1003, order, 4, rng);  // not a multiple of the block size
  cb.build_search_layout();
  ASSERT_TRUE(cb.has_search_layout());
  models::WeighterConfig full;
  full.bounded_search = false;  // every distance
  models::Weighter wt;
  wt.prepare(cb, full);
  for (int trial = 0; trial < 5; ++trial) {
    const auto w = query_near(cb, trial * 101, 0.03, rng);
    std::vector<double> p(4), h(order);
    wt.process(w.data(), nullptr, 0, p.data());
    dsp::lsf_weights(w.data(), order, h.data());
    for (int64_t i = 0; i < cb.n_codewords(); ++i) {
      double d = 0;
      for (int k = 0; k < order; ++k) d += h[k] * std::fabs(w[k] - cb.lsf_rad[i * order + k]);
      ASSERT_NEAR(wt.distances()[cb.search_pos[i]], d, 1e-5 * d + 1e-6) << "codeword " << i;
    }
  }
}

// The K nearest are selected exactly: the same set a full sort of (distance, index) gives, and the
// result equals the plain reference run on that set.
TEST(Weighter, NearestSelectionEqualsFullSortAndReference) {
  std::mt19937 rng(4);
  const int order = 20, n_pcs = 8, n = 5000, K = 256;
  auto cb = random_codebook(n, order, n_pcs, rng);
  cb.build_search_layout();
  models::WeighterConfig cfg;
  cfg.max_candidates = K;
  models::WeighterConfig full = cfg;
  full.bounded_search = false;
  models::Weighter wt, all_d;  // the default (bounded) search; every distance
  wt.prepare(cb, cfg);
  all_d.prepare(cb, full);
  int compared = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const auto w = query_near(cb, (trial * 577) % n, 0.01 + 0.02 * (trial % 3), rng);
    std::vector<double> p(n_pcs), p_ref(n_pcs);
    const auto r = wt.process(w.data(), nullptr, 0, p.data());
    all_d.process(w.data(), nullptr, 0, p_ref.data());
    ASSERT_EQ(r.n_candidates, K);
    std::vector<std::pair<float, int32_t>> all(n);
    for (int i = 0; i < n; ++i) all[i] = {all_d.distances()[cb.search_pos[i]], i};
    std::sort(all.begin(), all.end());
    std::vector<int32_t> want(K), got(wt.candidates(), wt.candidates() + K);
    for (int i = 0; i < K; ++i) want[i] = all[i].second;
    std::sort(want.begin(), want.end());
    std::sort(got.begin(), got.end());
    ASSERT_EQ(got, want) << "trial " << trial;
    const auto rr = models::reference_weigh(cb, cfg, w.data(), want.data(), K, p_ref.data());
    EXPECT_NEAR(r.lsf_error, rr.lsf_error, 1e-5 * rr.lsf_error);
    if (std::fabs(r.gamma - rr.gamma) < 1e-9) {
      ++compared;
      for (int k = 0; k < n_pcs; ++k) EXPECT_NEAR(p[k], p_ref[k], 1e-5) << "trial " << trial;
    }
  }
  EXPECT_GE(compared, 27) << "the PCs were compared with the reference in too few of the 30 trials (gamma near-ties)";
}

// The selection on the shapes that reach its other paths: fewer blocks than K (no threshold), a
// codebook that is not a whole number of blocks (padding lanes), small K, and exact ties (repeated
// codewords: the (distance, index) order decides within the histogram's edge bin).
TEST(Weighter, NearestSelectionExactOnEdgeShapesAndTies) {
  std::mt19937 rng(9);
  const int order = 20, n_pcs = 4;
  struct Shape { int n, k, repeats; };
  for (const Shape sh : {Shape{1000, 256, 1}, Shape{2049, 256, 1}, Shape{3001, 64, 1}, Shape{4000, 256, 4},
                         Shape{777, 5, 8}, Shape{5000, 256, 5000},  // all equal (crowded edge bin)
                         // K past 64 sorts by codeword: by a bitmap of the k (up to 4 k words of 64
                         // codewords), or by radix (more)
                         Shape{16000, 256, 1}, Shape{20000, 65, 1}}) {
    auto cb = random_codebook(sh.n / sh.repeats + 1, order, n_pcs, rng);
    // Each codeword repeated `repeats` times in a row: equal distances across neighbouring indices.
    models::Codebook rep;
    rep.lsf_order = order;
    rep.n_pcs = n_pcs;
    for (int i = 0; i < sh.n; ++i) {
      const int src = i / sh.repeats;
      rep.lsf_rad.insert(rep.lsf_rad.end(), cb.lsf_rad.begin() + src * order, cb.lsf_rad.begin() + (src + 1) * order);
      rep.pcs.insert(rep.pcs.end(), cb.pcs.begin() + src * n_pcs, cb.pcs.begin() + (src + 1) * n_pcs);
      rep.segment_of.push_back(i / 5);
    }
    rep.build_search_layout();
    models::WeighterConfig cfg;
    cfg.max_candidates = sh.k;
    cfg.prune_nats = 0;  // no pruning after the selection: every selected codeword is reported
    models::WeighterConfig full = cfg;
    full.bounded_search = false;
    models::Weighter wt, all_d;  // the default (bounded) search; every distance
    wt.prepare(rep, cfg);
    all_d.prepare(rep, full);
    for (int trial = 0; trial < 10; ++trial) {
      const auto w = query_near(rep, (trial * 397) % sh.n, 0.02, rng);
      std::vector<double> p(n_pcs), p_full(n_pcs);
      const auto r = wt.process(w.data(), nullptr, 0, p.data());
      all_d.process(w.data(), nullptr, 0, p_full.data());
      ASSERT_EQ(r.n_candidates, sh.k) << sh.n;
      std::vector<std::pair<float, int32_t>> all(sh.n);
      for (int i = 0; i < sh.n; ++i) all[i] = {all_d.distances()[rep.search_pos[i]], i};
      std::sort(all.begin(), all.end());
      std::vector<int32_t> want(sh.k), got(wt.candidates(), wt.candidates() + sh.k);
      if (sh.k > 64) {  // the softmax's order: by codeword, whichever search found them
        ASSERT_TRUE(std::is_sorted(got.begin(), got.end())) << "n " << sh.n << " k " << sh.k << " trial " << trial;
        ASSERT_TRUE(std::equal(got.begin(), got.end(), all_d.candidates())) << "n " << sh.n << " k " << sh.k;
      }
      for (int i = 0; i < sh.k; ++i) want[i] = all[i].second;
      std::sort(want.begin(), want.end());
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, want) << "n " << sh.n << " k " << sh.k << " repeats " << sh.repeats << " trial " << trial;
    }
  }
}

// Whole-codebook mode on a codebook too big for the default K still equals the plain reference.
TEST(Weighter, WholeCodebookModeEqualsReference) {
  std::mt19937 rng(5);
  const int order = 16, n_pcs = 5, n = 2000;
  auto cb = random_codebook(n, order, n_pcs, rng);
  cb.build_search_layout();
  models::WeighterConfig cfg;
  cfg.max_candidates = 0;
  models::Weighter wt;
  wt.prepare(cb, cfg);
  int compared = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const auto w = query_near(cb, trial * 97, 0.02, rng);
    std::vector<double> p(n_pcs), p_ref(n_pcs);
    const auto r = wt.process(w.data(), nullptr, 0, p.data());
    const auto rr = models::reference_weigh(cb, cfg, w.data(), nullptr, 0, p_ref.data());
    EXPECT_NEAR(r.lsf_error, rr.lsf_error, 1e-5 * rr.lsf_error);
    if (std::fabs(r.gamma - rr.gamma) > 1e-9) continue;
    ++compared;
    for (int k = 0; k < n_pcs; ++k) EXPECT_NEAR(p[k], p_ref[k], 1e-5);
  }
  EXPECT_GE(compared, 8);
}

// Review finding: after the selection kept fewer than max_candidates (non-finite distances, as a
// corrupt codebook gives), the softmax loop ran to max_candidates and read stale candidates (the
// previous frame's, or codeword 0). Now only this frame's selection counts: the result equals a
// weighter over the finite codewords alone, and stays finite.
TEST(Weighter, FewerFiniteCodewordsThanCandidatesUsesOnlyThisFramesSelection) {
  std::mt19937 rng(11);
  const int order = 20, n_pcs = 4;
  auto good = random_codebook(200, order, n_pcs, rng);
  models::Codebook mixed = good;
  for (int i = 0; i < 104; ++i) {  // codewords 200..303 (whole blocks): NaN LSFs
    for (int k = 0; k < order; ++k) mixed.lsf_rad.push_back(NAN);
    for (int k = 0; k < n_pcs; ++k) mixed.pcs.push_back(1e6f);
    mixed.segment_of.push_back(0);
  }
  good.build_search_layout();
  mixed.build_search_layout();
  models::WeighterConfig cfg;
  cfg.max_candidates = 256;  // more than the 200 finite codewords
  models::Weighter a, b;
  a.prepare(good, cfg);
  b.prepare(mixed, cfg);
  for (int f = 0; f < 5; ++f) {
    const auto w = query_near(good, 17 * f + 3, 0.02, rng);
    std::vector<double> pa(n_pcs), pb(n_pcs);
    a.process(w.data(), nullptr, 0, pa.data());
    b.process(w.data(), nullptr, 0, pb.data());
    for (int k = 0; k < n_pcs; ++k) {
      ASSERT_TRUE(std::isfinite(pb[k])) << "frame " << f;
      EXPECT_NEAR(pb[k], pa[k], 1e-9) << "frame " << f << " pc " << k;
    }
  }
}

// Eq. 5's energy term, d_i = sum_k h_k |w_k - L_ik| + beta mean_k(h_k) |e_t - e_i|, in both search
// paths (the blocked SIMD pass, where e is one more dimension, and a text-assisted subset) against
// the plain reference; the K nearest are the K nearest by the energy-extended distance; beta = 0 and
// NaN energy give exactly the LSF-only weighter.
TEST(Weighter, EnergyTermMatchesReferenceInBothPaths) {
  std::mt19937 rng(21);
  const int order = 20, n_pcs = 6, n = 3000, K = 256;
  auto cb = random_codebook(n, order, n_pcs, rng);
  std::uniform_real_distribution<double> ue(-6.0, 0.0);
  for (int i = 0; i < n; ++i) cb.energy.push_back(static_cast<float>(ue(rng)));
  cb.build_search_layout();
  ASSERT_EQ(cb.search_dims(), order + 1);
  auto plain = cb;  // the same LSFs without energies
  plain.energy.clear();
  plain.build_search_layout();
  for (double beta : {0.5, 1.0, 2.0}) {
    models::WeighterConfig cfg;
    cfg.energy_weight = beta;
    cfg.max_candidates = K;
    models::Weighter wt;
    wt.prepare(cb, cfg);
    std::vector<int32_t> subset;
    for (int i = 0; i < n; i += 3) subset.push_back(i);
    int compared = 0;
    for (int trial = 0; trial < 30; ++trial) {
      const auto w = query_near(cb, (trial * 331) % n, 0.02, rng);
      const double e_t = ue(rng);
      std::vector<double> p(n_pcs), p_ref(n_pcs);
      // Blocked path: the K selected are the K nearest by the extended distance.
      const auto r = wt.process(w.data(), e_t, nullptr, 0, p.data());
      std::vector<double> h(order), d(n);
      dsp::lsf_weights(w.data(), order, h.data());
      double h_mean = 0;
      for (double v : h) h_mean += v / order;
      std::vector<std::pair<double, int32_t>> all(n);
      for (int i = 0; i < n; ++i) {
        double di = beta * h_mean * std::fabs(e_t - cb.energy[i]);
        for (int k = 0; k < order; ++k) di += h[k] * std::fabs(w[k] - cb.lsf_rad[i * order + k]);
        all[i] = {di, i};
      }
      std::sort(all.begin(), all.end());
      std::vector<int32_t> got(wt.candidates(), wt.candidates() + r.n_candidates);
      expect_k_nearest(all, got, K, cfg, "beta " + std::to_string(beta) + " trial " + std::to_string(trial));
      const auto rr = models::reference_weigh(cb, cfg, w.data(), got.data(), static_cast<int64_t>(got.size()), p_ref.data(), e_t);
      if (std::fabs(r.gamma - rr.gamma) < 1e-9) {
        ++compared;
        for (int k = 0; k < n_pcs; ++k) EXPECT_NEAR(p[k], p_ref[k], 1e-5) << "beta " << beta << " trial " << trial;
      }
      // Subset path (text-assisted).
      const auto rs = wt.process(w.data(), e_t, subset.data(), static_cast<int64_t>(subset.size()), p.data());
      std::vector<int32_t> sub_got(wt.candidates(), wt.candidates() + rs.n_candidates);
      const auto rrs = models::reference_weigh(cb, cfg, w.data(), sub_got.data(), static_cast<int64_t>(sub_got.size()), p_ref.data(), e_t);
      if (std::fabs(rs.gamma - rrs.gamma) < 1e-9)
        for (int k = 0; k < n_pcs; ++k) EXPECT_NEAR(p[k], p_ref[k], 1e-5) << "subset, beta " << beta << " trial " << trial;
      for (int32_t c : sub_got) ASSERT_EQ(c % 3, 0) << "a codeword outside the subset";
    }
    EXPECT_GE(compared, 27) << "beta " << beta;
  }
  // beta = 0, or no frame energy: exactly the LSF-only search.
  models::WeighterConfig off;
  off.energy_weight = 0.0;
  models::Weighter a, b, c;
  a.prepare(cb, off);
  b.prepare(plain, {});
  c.prepare(cb, {});
  for (int trial = 0; trial < 10; ++trial) {
    const auto w = query_near(cb, trial * 101, 0.02, rng);
    std::vector<double> pa(n_pcs), pb(n_pcs), pc(n_pcs);
    const auto ra = a.process(w.data(), -2.0, nullptr, 0, pa.data());
    std::vector<int32_t> ca(a.candidates(), a.candidates() + ra.n_candidates);
    const auto rb = b.process(w.data(), -2.0, nullptr, 0, pb.data());
    std::vector<int32_t> cbs(b.candidates(), b.candidates() + rb.n_candidates);
    const auto rc = c.process(w.data(), std::nan(""), nullptr, 0, pc.data());
    std::vector<int32_t> cc(c.candidates(), c.candidates() + rc.n_candidates);
    // The same codewords (the two codebooks' search orders differ, and with them the order of the
    // softmax's sums: equal within rounding).
    for (auto* v : {&ca, &cbs, &cc}) std::sort(v->begin(), v->end());
    EXPECT_EQ(ca, cbs);
    EXPECT_EQ(cc, cbs);
    EXPECT_EQ(ra.gamma, rb.gamma);
    EXPECT_EQ(rc.gamma, rb.gamma);
    for (int k = 0; k < n_pcs; ++k) {
      EXPECT_NEAR(pa[k], pb[k], 1e-12);
      EXPECT_NEAR(pc[k], pb[k], 1e-12);
    }
  }
  EXPECT_FALSE(b.uses_energy());
  EXPECT_FALSE(a.uses_energy());
  EXPECT_TRUE(c.uses_energy());
}

namespace {
// The bounded search against the full one, frame by frame over a sequence of queries (the bound
// comes from the previous frame): the same candidates, gamma, distances and PCs, bit for bit.
// Returns the share of blocks whose Eq. 5 pass the bounded search began.
double expect_bounded_equals_full(const models::Codebook& cb, const models::WeighterConfig& cfg,
                                  const std::vector<std::vector<double>>& queries, const std::vector<double>& energy,
                                  const std::string& what) {
  models::WeighterConfig full = cfg;
  full.bounded_search = false;
  models::Weighter bounded, all;
  bounded.prepare(cb, cfg);
  all.prepare(cb, full);
  std::vector<double> pb(cb.n_pcs), pa(cb.n_pcs);
  for (size_t t = 0; t < queries.size(); ++t) {
    const double e = energy.empty() ? std::nan("") : energy[t];
    const auto rb = bounded.process(queries[t].data(), e, nullptr, 0, pb.data());
    const auto ra = all.process(queries[t].data(), e, nullptr, 0, pa.data());
    std::vector<int32_t> cb_(bounded.candidates(), bounded.candidates() + rb.n_candidates);
    std::vector<int32_t> ca(all.candidates(), all.candidates() + ra.n_candidates);
    EXPECT_EQ(cb_, ca) << what << " frame " << t;  // the same codewords, in the same order
    EXPECT_EQ(rb.gamma, ra.gamma) << what << " frame " << t;
    EXPECT_EQ(rb.min_distance, ra.min_distance) << what << " frame " << t;
    EXPECT_EQ(rb.lsf_error, ra.lsf_error) << what << " frame " << t;
    EXPECT_EQ(pb, pa) << what << " frame " << t;
    if (testing::Test::HasFailure()) return 1.0;
  }
  EXPECT_EQ(all.kept_blocks_, all.searched_blocks_);
  return static_cast<double>(bounded.kept_blocks_) / static_cast<double>(bounded.searched_blocks_);
}
}  // namespace

// Real speech of each speaker as the weighter sees it: LSF frames and their energy terms. False
// without the shared data.
bool speech_frames(const models::Model& model, std::vector<std::vector<double>>* queries, std::vector<double>* energy) {
  for (const char* utt : {"CXYFNE10", "DPMNE06", "JJWMNE10"}) {
    const std::string wav = std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/" + utt + ".wav";
    if (!io::file_exists(wav)) return false;
    const auto f = dsp::analyze_signal(io::read_audio(wav, model.analysis.sample_rate_hz), model.analysis);
    const double ref = models::loudest_db(f.lpc_energy_db);
    for (int64_t t = 0; t < f.n_frames; ++t) {
      queries->emplace_back(f.lsf(t), f.lsf(t) + f.order);
      energy->push_back(models::energy_norm(f.lpc_energy_db[t], ref));
    }
  }
  return true;
}

// Fills q and e from speech_frames, or ends the test: a failure under CI=true, else a skip.
#define SPEECH_FRAMES_OR_SKIP(model, q, e)                                                          \
  if (!speech_frames(model, &q, &e)) {                                                              \
    if (std::getenv("CI")) FAIL() << "no shared data at " << SPEECHFACE_DATA_DIR << " (CI=true: required)"; \
    GTEST_SKIP() << "no shared data at " << SPEECHFACE_DATA_DIR;                                    \
  }

// Real data: the built-in model's codebook and real speech from each speaker, at K = 1, 20 (the
// default), 64 (the largest with the heap), 65 and 100 (buffered, codeword order) and 256 (the largest
// it runs at), with and without the energy term. The bound must also do its job: most blocks skipped
// at the default, and at K = 256 still most.
TEST(Weighter, BoundedSearchEqualsFullSearchOnRealSpeech) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> queries;
  std::vector<double> energy;
  SPEECH_FRAMES_OR_SKIP(model, queries, energy);
  ASSERT_GT(queries.size(), 500u);
  for (int k : {1, 20, 64, 65, 100, 256}) {
    models::WeighterConfig cfg;
    cfg.max_candidates = k;
    const double kept = expect_bounded_equals_full(model.codebook, cfg, queries, energy, "K " + std::to_string(k));
    std::printf("K %d: %.1f %% of %lld blocks searched over %zu frames\n", k, 100.0 * kept,
                static_cast<long long>(model.codebook.n_blocks()), queries.size());
    if (k == 20) EXPECT_LT(kept, 0.5) << "the bound skipped too little";
    if (k == 256) EXPECT_LT(kept, 0.5) << "the bound skipped too little at K = 256";
    cfg.energy_weight = 0.0;
    expect_bounded_equals_full(model.codebook, cfg, queries, {}, "no energy, K " + std::to_string(k));
  }
}

namespace {
// A frame's Eq. 5 inputs as the search takes them (floats; the energy term as one more dimension,
// weight beta * mean h): an independent transcription of Weighter::query.
void search_query(const models::Codebook& cb, const std::vector<double>& lsf, double e, float* wf, float* hf) {
  const int order = cb.lsf_order;
  std::vector<double> h(order);
  dsp::lsf_weights(lsf.data(), order, h.data());
  double h_mean = 0.0;
  for (int k = 0; k < order; ++k) {
    wf[k] = static_cast<float>(lsf[k]);
    hf[k] = static_cast<float>(h[k]);
    h_mean += h[k] / order;
  }
  if (cb.has_energy()) {
    wf[order] = static_cast<float>(e);
    hf[order] = static_cast<float>(models::WeighterConfig{}.energy_weight * h_mean);
  }
}
// Eq. 5 of the codeword at search position pos, in double.
double eq5_at(const models::Codebook& cb, int64_t pos, const float* wf, const float* hf) {
  const int32_t cw = cb.search_order[pos];
  double d = 0.0;
  for (int k = 0; k < cb.lsf_order; ++k) d += hf[k] * std::fabs(static_cast<double>(wf[k]) - cb.lsf_rad[cw * cb.lsf_order + k]);
  if (cb.has_energy()) d += hf[cb.lsf_order] * std::fabs(static_cast<double>(wf[cb.lsf_order]) - cb.energy[cw]);
  return d;
}
}  // namespace

// The cell bound (models/weighter/cell_bound.h) on real speech and the built-in codebook, in blocks of 8 and
// of 16: each codeword's bound is at most its Eq. 5 distance, each block box's at most its codewords'
// bounds, and it does its job: at the 20th nearest's distance it keeps under 1 % of the codewords.
TEST(CellBound, LowerBoundsEq5OnRealSpeech) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> queries;
  std::vector<double> energy;
  SPEECH_FRAMES_OR_SKIP(model, queries, energy);
  for (int block : {8, 16}) {
    models::Codebook cb = model.codebook;
    cb.build_search_layout(block);
    const int64_t n = cb.n_codewords();
    double kept = 0.0;
    int64_t frames = 0;
    for (size_t t = 0; t < queries.size(); t += 3, ++frames) {
      float wf[dsp::kMaxLpcOrder + 1], hf[dsp::kMaxLpcOrder + 1];
      search_query(cb, queries[t], energy[t], wf, hf);
      models::CellQuery q;
      models::make_cell_query(cb, wf, hf, &q);
      ASSERT_GT(q.scale, 0.0);
      std::vector<double> d(n);
      std::vector<int32_t> bound(n);
      for (int64_t p = 0; p < n; ++p) {
        d[p] = eq5_at(cb, p, wf, hf);
        bound[p] = models::cell_bound_of(cb, p, q);
        ASSERT_LE(bound[p] * q.scale, d[p] * (1.0 + 1e-9)) << "block " << block << " frame " << t << " position " << p;
      }
      for (int64_t b = 0; b < cb.n_blocks(); ++b) {
        const int32_t box = models::cell_box_bound_of(cb, b, q);
        for (int64_t p = b * block; p < std::min(n, (b + 1) * block); ++p)
          ASSERT_LE(box, bound[p]) << "block " << block << " frame " << t << " block " << b;
      }
      std::vector<double> sorted = d;
      std::nth_element(sorted.begin(), sorted.begin() + 19, sorted.end());
      const int32_t thr = q.threshold(sorted[19]);
      kept += static_cast<double>(std::count_if(bound.begin(), bound.end(), [&](int32_t v) { return v <= thr; })) / n;
    }
    std::printf("blocks of %d: the cell bound keeps %.2f %% of %lld codewords at the 20th nearest's distance\n", block,
                100.0 * kept / frames, static_cast<long long>(n));
    EXPECT_LT(kept / frames, 0.01) << "the cell bound is too loose";
  }
}

// A codebook with more LSFs than the analysis makes (kMaxLpcOrder) has no search layout: a clear
// error, not a frame's arrays overrun.
TEST(CellBound, RefusesMoreDimensionsThanTheAnalysisMakes) {
  std::mt19937 rng(5);
  models::Codebook cb = random_codebook(40, dsp::kMaxLpcOrder + 1, 3, rng);
  EXPECT_THROW(cb.build_search_layout(), std::invalid_argument);
  models::Weighter w;
  EXPECT_THROW(w.prepare(cb, {}), std::invalid_argument);
  models::Codebook ok = random_codebook(40, dsp::kMaxLpcOrder, 3, rng);
  EXPECT_NO_THROW(ok.build_search_layout());
}

// The SIMD kernels (AVX-512 VNNI for blocks of 16, AVX2 for blocks of 8, where the CPU has them) list the
// same blocks as the plain one, group by group, at thresholds from none kept to all, with probed
// blocks skipped.
TEST(CellBound, KernelsEqualThePlainKernel) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> queries;
  std::vector<double> energy;
  SPEECH_FRAMES_OR_SKIP(model, queries, energy);
  for (int block : {8, 16}) {
    models::Codebook cb = model.codebook;
    cb.build_search_layout(block);
    std::printf("blocks of %d: the %s kernel\n", block, models::cell_kernel(block));
    int64_t listed = 0;
    for (size_t t = 0; t < queries.size(); t += 25) {
      float wf[dsp::kMaxLpcOrder + 1], hf[dsp::kMaxLpcOrder + 1];
      search_query(cb, queries[t], energy[t], wf, hf);
      models::CellQuery q;
      models::make_cell_query(cb, wf, hf, &q);
      for (double thr : {0.0, 0.5, 1.0, 2.0, 5.0, 1e30}) {
        const int32_t it = q.threshold(thr);
        for (int64_t g = 0; g < cb.n_groups(); ++g) {
          const uint32_t skip = static_cast<uint32_t>(g * 2654435761u) & 0x1111u;
          int32_t fast[16], plain[16];
          int boxed_fast = 0, boxed_plain = 0;
          models::force_plain_cell_kernel(false);
          const int n_fast = models::cell_filter_group(cb, g, q, it, skip, fast, &boxed_fast);
          models::force_plain_cell_kernel(true);
          const int n_plain = models::cell_filter_group(cb, g, q, it, skip, plain, &boxed_plain);
          models::force_plain_cell_kernel(false);
          ASSERT_EQ(n_fast, n_plain) << "block " << block << " frame " << t << " group " << g << " thr " << thr;
          ASSERT_EQ(boxed_fast, boxed_plain) << "block " << block << " frame " << t << " group " << g;
          for (int i = 0; i < n_fast; ++i) ASSERT_EQ(fast[i], plain[i]);
          listed += n_fast;
        }
      }
    }
    EXPECT_GT(listed, 0);
  }
}

// Random codebooks on the shapes that reach the edges: not a whole number of blocks, exact ties
// (repeated codewords), K one less than the codebook, K = 1, corrupt (NaN) codewords mixed in, and
// queries that jump (a loose bound) as well as ones that walk.
TEST(Weighter, BoundedSearchEqualsFullSearchOnEdgeShapes) {
  std::mt19937 rng(31);
  const int order = 20, n_pcs = 5;
  // corrupt: the values of n_corrupt codewords in every 97: NaN, or huge (whole groups of them, whose
  // box bounds overflow to +inf).
  struct Shape { int n, k, repeats; float corrupt; int n_corrupt; };
  for (const Shape sh : {Shape{1003, 20, 1, 0.0f, 0}, Shape{4000, 64, 4, 0.0f, 0}, Shape{65, 64, 1, 0.0f, 0},
                         Shape{2049, 1, 1, 0.0f, 0}, Shape{3000, 20, 3, NAN, 1}, Shape{3000, 20, 3, 3e38f, 70},
                         Shape{640, 20, 640, 0.0f, 0},
                         // K past the heap's 64 (buffered, codeword order), up to one less than the codebook
                         Shape{1003, 256, 1, 0.0f, 0}, Shape{4000, 100, 4, 0.0f, 0}, Shape{257, 256, 1, 0.0f, 0},
                         Shape{3000, 256, 3, NAN, 1}, Shape{3000, 256, 3, 3e38f, 70}, Shape{640, 200, 640, 0.0f, 0}}) {
    const auto base = random_codebook(sh.n / sh.repeats + 1, order, n_pcs, rng);
    models::Codebook cb;
    cb.lsf_order = order;
    cb.n_pcs = n_pcs;
    std::uniform_real_distribution<double> ue(-5.0, 0.0);
    for (int i = 0; i < sh.n; ++i) {
      const int src = i / sh.repeats;
      const bool corrupt = (i + 92) % 97 < sh.n_corrupt;
      for (int k = 0; k < order; ++k) cb.lsf_rad.push_back(corrupt ? sh.corrupt : base.lsf_rad[src * order + k]);
      cb.pcs.insert(cb.pcs.end(), base.pcs.begin() + src * n_pcs, base.pcs.begin() + (src + 1) * n_pcs);
      cb.segment_of.push_back(i / 5);
      cb.energy.push_back(static_cast<float>(ue(rng)));
    }
    cb.build_search_layout();
    std::vector<std::vector<double>> queries;
    std::vector<double> energy;
    for (int t = 0; t < 40; ++t) {
      const int at = t % 10 == 9 ? (t * 7919) % sh.n : (t / 2) % sh.n;  // walking, with jumps
      auto w = query_near(base, at / sh.repeats, 0.01, rng);
      queries.push_back(w);
      energy.push_back(ue(rng));
    }
    models::WeighterConfig cfg;
    cfg.max_candidates = sh.k;
    expect_bounded_equals_full(cb, cfg, queries, energy, "n " + std::to_string(sh.n) + " k " + std::to_string(sh.k));
  }
}

// Weighters sharing one scratch (a pool worker's streams) give, frame by frame, what each gives with
// its own: interleaved real speech of three speakers on the built-in codebook at K = 20 (bounded),
// K = 256 and over a subset, beside a smaller random codebook (other sizes, the whole-codebook
// softmax) on the same scratch. A scratch fitted to a smaller codebook is refused, and back on its
// own scratch a weighter goes on as before.
TEST(Weighter, SharedScratchEqualsOwnScratch) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> queries;
  std::vector<double> energy;
  SPEECH_FRAMES_OR_SKIP(model, queries, energy);
  std::mt19937 rng(5);
  const auto small = random_codebook(300, model.codebook.lsf_order, 4, rng);
  std::vector<int32_t> subset;
  for (int32_t i = 0; i < model.codebook.n_codewords(); i += 7) subset.push_back(i);
  struct Lane { const models::Codebook* cb; int k; bool subset; };
  const std::vector<Lane> lanes = {{&model.codebook, 20, false}, {&model.codebook, 20, false},
                                   {&model.codebook, 256, false}, {&model.codebook, 20, true}, {&small, 0, false}};
  const size_t n = lanes.size();
  std::vector<models::Weighter> shared(n), own(n);
  models::WeighterScratch scratch;
  for (size_t l = 0; l < n; ++l) {
    models::WeighterConfig cfg;
    cfg.max_candidates = lanes[l].k;
    shared[l].prepare(*lanes[l].cb, cfg);
    own[l].prepare(*lanes[l].cb, cfg);
    shared[l].fit_scratch(scratch);
  }
  for (size_t l = 0; l < n; ++l) ASSERT_TRUE(shared[l].share_scratch(&scratch)) << "lane " << l;
  const int64_t n_q = static_cast<int64_t>(queries.size());
  auto step = [&](models::Weighter& w, size_t l, int64_t t) {
    const int64_t q = (t + static_cast<int64_t>(l) * 97) % n_q;  // each lane its own place in the speech
    std::vector<double> pcs(static_cast<size_t>(lanes[l].cb->n_pcs));
    const auto r = lanes[l].subset
                       ? w.process(queries[q].data(), energy[q], subset.data(), static_cast<int64_t>(subset.size()), pcs.data())
                       : w.process(queries[q].data(), energy[q], nullptr, 0, pcs.data());
    return std::make_pair(r, pcs);
  };
  for (int64_t t = 0; t < 400; ++t)
    for (size_t l = 0; l < n; ++l) {
      const auto a = step(shared[l], l, t), b = step(own[l], l, t);
      ASSERT_EQ(a.first.gamma, b.first.gamma) << "lane " << l << " frame " << t;
      ASSERT_EQ(a.first.min_distance, b.first.min_distance) << "lane " << l << " frame " << t;
      ASSERT_EQ(a.first.n_candidates, b.first.n_candidates) << "lane " << l << " frame " << t;
      ASSERT_EQ(a.second, b.second) << "lane " << l << " frame " << t;
    }
  models::WeighterScratch too_small;
  own[4].fit_scratch(too_small);
  EXPECT_FALSE(shared[0].share_scratch(&too_small));  // 300 codewords' scratch for 16k: refused
  for (size_t l = 0; l < n; ++l) ASSERT_TRUE(shared[l].share_scratch(nullptr));
  for (int64_t t = 400; t < 500; ++t)
    for (size_t l = 0; l < n; ++l) ASSERT_EQ(step(shared[l], l, t).second, step(own[l], l, t).second) << "lane " << l;
}

// The search layout's blocks of 8 and of 16 codewords (16 where the CPU has AVX-512) give the same
// results: real speech on the built-in codebook and a random codebook that is not a whole number of
// either block, with repeated (tied) codewords. Up to K = 256 (the bounded search, candidates in
// (distance, index) order to 64, in codeword order beyond) bit for bit. Over the whole codebook the
// same candidates, the same smallest distance and Eq. 7 criterion within float rounding (the softmax
// sums in another candidate order), so the same gamma and PCs but where two gammas' criteria tie
// within rounding (at most 1 % of frames). Each layout's bounded search also equals its own full search.
TEST(Weighter, BlocksOf8And16GiveTheSameResults) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> speech;
  std::vector<double> speech_e;
  SPEECH_FRAMES_OR_SKIP(model, speech, speech_e);
  ASSERT_GT(speech.size(), 500u);
  std::mt19937 rng(17);
  const models::Codebook ties = ties_codebook(model.codebook.lsf_order, rng);
  std::vector<std::vector<double>> walk;
  for (int t = 0; t < 200; ++t) walk.push_back(query_near(ties, (t * 13) % 1003, 0.01, rng));
  struct Case { const models::Codebook* cb; const std::vector<std::vector<double>>* q; const std::vector<double>* e; std::string what; };
  const std::vector<double> none;
  for (const Case& c : {Case{&model.codebook, &speech, &speech_e, "speech"}, Case{&ties, &walk, &none, "ties"}}) {
    models::Codebook b8 = *c.cb, b16 = *c.cb;
    b8.build_search_layout(8);
    b16.build_search_layout(16);
    ASSERT_EQ(b8.block, 8);
    ASSERT_EQ(b16.block, 16);
    ASSERT_TRUE(b8.has_search_layout() && b16.has_search_layout());
    for (int k : {1, 20, 64, 100, 256, 0}) {
      const std::string what = c.what + " K " + std::to_string(k);
      models::WeighterConfig cfg;
      cfg.max_candidates = k;
      if (k >= 1 && k <= 256) {  // the bounded search
        expect_bounded_equals_full(b8, cfg, *c.q, *c.e, what + " blocks of 8");
        expect_bounded_equals_full(b16, cfg, *c.q, *c.e, what + " blocks of 16");
      }
      models::Weighter w8, w16;
      w8.prepare(b8, cfg);
      w16.prepare(b16, cfg);
      std::vector<double> p8(c.cb->n_pcs), p16(c.cb->n_pcs);
      int flips = 0;  // K = 256 / whole codebook: frames whose gamma differs
      for (size_t t = 0; t < c.q->size(); ++t) {
        const double e = c.e->empty() ? std::nan("") : (*c.e)[t];
        const auto r8 = w8.process((*c.q)[t].data(), e, nullptr, 0, p8.data());
        const auto r16 = w16.process((*c.q)[t].data(), e, nullptr, 0, p16.data());
        std::vector<int32_t> c8(w8.candidates(), w8.candidates() + r8.n_candidates);
        std::vector<int32_t> c16(w16.candidates(), w16.candidates() + r16.n_candidates);
        ASSERT_EQ(r8.min_distance, r16.min_distance) << what << " frame " << t;
        if (k >= 1 && k <= 256) {  // candidates in the same order: the same bits
          ASSERT_EQ(r8.gamma, r16.gamma) << what << " frame " << t;
          ASSERT_EQ(c8, c16) << what << " frame " << t;
          ASSERT_EQ(p8, p16) << what << " frame " << t;
        } else {
          std::sort(c8.begin(), c8.end());
          std::sort(c16.begin(), c16.end());
          ASSERT_EQ(c8, c16) << what << " frame " << t;
          ASSERT_NEAR(r8.lsf_error, r16.lsf_error, 1e-9 * (1.0 + r8.lsf_error)) << what << " frame " << t;
          if (r8.gamma != r16.gamma) {  // two gammas' criteria within rounding of each other
            ++flips;
            continue;
          }
          for (int j = 0; j < c.cb->n_pcs; ++j)
            ASSERT_NEAR(p8[j], p16[j], 1e-9 * (1.0 + std::fabs(p8[j]))) << what << " frame " << t << " pc " << j;
        }
      }
      if (k == 0) std::printf("%s: gamma differs in %d of %zu frames\n", what.c_str(), flips, c.q->size());
      EXPECT_LE(flips, static_cast<int>(c.q->size() / 100)) << what;
    }
  }
  EXPECT_THROW(models::Codebook(ties).build_search_layout(12), std::invalid_argument);
}

namespace {
// S streams, each its own Weighter, weighing frames from `queries` (stream s starts at frame 37 s, so
// the frames differ), once one by one with process() and once through a WeighterBatch of `capacity`
// (all streams' frame t queued, run whenever full): the same candidates in the same order, the same
// result fields and PCs, bit for bit. Streams alternate between the codebooks given (frames of
// different codebooks must not share a pass). Returns the batch's shared frames.
int64_t expect_batch_equals_one_by_one(const std::vector<const models::Codebook*>& cbs, const models::WeighterConfig& cfg,
                                       const std::vector<std::vector<double>>& queries, const std::vector<double>& energy,
                                       int n_streams, int capacity, int64_t n_frames, const std::string& what) {
  std::vector<std::unique_ptr<models::Weighter>> one(n_streams), batched(n_streams);
  models::WeighterBatch batch(capacity);
  for (int s = 0; s < n_streams; ++s) {
    const models::Codebook& cb = *cbs[static_cast<size_t>(s) % cbs.size()];
    one[s] = std::make_unique<models::Weighter>();
    batched[s] = std::make_unique<models::Weighter>();
    one[s]->prepare(cb, cfg);
    batched[s]->prepare(cb, cfg);
    batch.fit(*batched[s]);
  }
  const int max_pcs = 64;
  std::vector<double> p1(static_cast<size_t>(n_streams) * max_pcs), pb(p1.size());
  std::vector<models::WeighterResult> r1(n_streams), rb(n_streams);
  for (int64_t t = 0; t < n_frames; ++t) {
    auto frame = [&](int s) { return static_cast<size_t>((t + 37 * s) % static_cast<int64_t>(queries.size())); };
    for (int s = 0; s < n_streams; ++s) {
      const size_t f = frame(s);
      r1[s] = one[s]->process(queries[f].data(), energy.empty() ? std::nan("") : energy[f], nullptr, 0, &p1[s * max_pcs]);
      if (batch.full()) batch.run();
      EXPECT_TRUE(batch.add(batched[s].get(), queries[f].data(), energy.empty() ? std::nan("") : energy[f], &pb[s * max_pcs], &rb[s]));
    }
    batch.run();
    EXPECT_EQ(batch.size(), 0);
    for (int s = 0; s < n_streams; ++s) {
      const int n_pcs = cbs[static_cast<size_t>(s) % cbs.size()]->n_pcs;
      const std::string at = what + " stream " + std::to_string(s) + " frame " + std::to_string(t);
      const bool same = rb[s].gamma == r1[s].gamma && rb[s].min_distance == r1[s].min_distance &&
                        rb[s].lsf_error == r1[s].lsf_error && rb[s].n_candidates == r1[s].n_candidates &&
                        std::equal(one[s]->candidates(), one[s]->candidates() + r1[s].n_candidates, batched[s]->candidates()) &&
                        std::equal(&p1[s * max_pcs], &p1[s * max_pcs] + n_pcs, &pb[s * max_pcs]);
      EXPECT_TRUE(same) << at << ": gamma " << rb[s].gamma << " / " << r1[s].gamma << ", d_min " << rb[s].min_distance
                        << " / " << r1[s].min_distance << ", candidates " << rb[s].n_candidates << " / " << r1[s].n_candidates;
      if (!same) return -1;
    }
  }
  for (int s = 0; s < n_streams; ++s) EXPECT_EQ(batched[s]->kept_blocks_, one[s]->kept_blocks_) << what;
  return batch.shared_frames;
}
}  // namespace

// One pass over the codebook for many streams' frames (a live pool's tick) gives each frame exactly
// what Weighter::process gives it: real speech on the built-in codebook and a random codebook with
// ties at both block sizes; K = 256 with the bounded search off, K = 512 (past the bounded search's
// 256), the whole codebook, K larger than the codebook (all of it selected); batches split across
// runs (7 streams, capacity 3); two codebooks in one batch, never in one pass; the bounded search
// (K = 20 and 256), never shared.
TEST(WeighterBatch, EqualsOneByOne) {
  const auto& model = models::builtin_model();
  std::vector<std::vector<double>> speech;
  std::vector<double> speech_e;
  SPEECH_FRAMES_OR_SKIP(model, speech, speech_e);
  std::mt19937 rng(23);
  const models::Codebook ties = ties_codebook(model.codebook.lsf_order, rng);
  std::vector<std::vector<double>> walk;
  for (int t = 0; t < 150; ++t) walk.push_back(query_near(ties, (t * 13) % 1003, 0.01, rng));
  const std::vector<double> none;
  for (int block : {8, 16}) {
    models::Codebook b = ties;
    b.build_search_layout(block);
    const std::string at = " blocks of " + std::to_string(block);
    for (int k : {256, 512, 0, 5000}) {
      models::WeighterConfig cfg;
      cfg.max_candidates = k;
      cfg.bounded_search = k != 256;
      const int64_t shared = expect_batch_equals_one_by_one({&b}, cfg, walk, none, 7, 3, 40, "ties K " + std::to_string(k) + at);
      EXPECT_EQ(shared, 6 * 40) << "groups of 3, 3 and 1 per frame: the 1 is weighed alone";
    }
    models::WeighterConfig bounded;  // K = 20 and 256: the bounded search, never shared, still exact
    EXPECT_EQ(expect_batch_equals_one_by_one({&b}, bounded, walk, none, 5, 4, 20, "ties K 20" + at), 0);
    bounded.max_candidates = 256;
    EXPECT_EQ(expect_batch_equals_one_by_one({&b}, bounded, walk, none, 5, 4, 20, "ties K 256 bounded" + at), 0);
  }
  models::WeighterConfig k256;
  k256.max_candidates = 256;
  k256.bounded_search = false;  // shared passes
  EXPECT_EQ(expect_batch_equals_one_by_one({&model.codebook}, k256, speech, speech_e, 9, 8, 120, "speech K 256"), 8 * 120);  // 8 + 1 a frame
  models::WeighterConfig no_energy = k256;
  no_energy.energy_weight = 0.0;
  EXPECT_GT(expect_batch_equals_one_by_one({&model.codebook}, no_energy, speech, none, 4, 4, 60, "speech K 256 no energy"), 0);
  // Two codebooks alternating (a pool serving two models): each pass holds one codebook's frames only.
  models::Codebook other = ties;
  other.build_search_layout(model.codebook.block);
  std::vector<std::vector<double>> speech_short(speech.begin(), speech.begin() + 200);
  const int64_t mixed = expect_batch_equals_one_by_one({&model.codebook, &other}, k256, speech_short, none, 6, 6, 30, "two codebooks");
  EXPECT_EQ(mixed, 6 * 30);  // each batch of 6: three frames of each, two passes
}

// Eq. 5's per-LSF weights a_k and a fitted beta (a model property, format 4): with them folded into
// h_k, the bounded search and the full pass select the K nearest by the weighted distance (computed
// here by hand, in double) and weigh them as reference_weigh does, at K = 20 and 256. All a_k = 1
// gives bit for bit what no weights give; config.model_energy_weight = false keeps the caller's beta.
TEST(Weighter, LsfWeightsMatchReferenceInBothSearchPaths) {
  std::mt19937 rng(38);
  const int order = 20, n_pcs = 6, n = 4000;
  auto cb = random_codebook(n, order, n_pcs, rng);
  std::uniform_real_distribution<double> ue(-6.0, 0.0), ua(std::log(0.2), std::log(5.0));
  for (int i = 0; i < n; ++i) cb.energy.push_back(static_cast<float>(ue(rng)));
  auto plain = cb;
  plain.build_search_layout();
  for (int k = 0; k < order; ++k) cb.lsf_weight.push_back(static_cast<float>(std::exp(ua(rng))));
  cb.fitted_energy_weight = 0.4;
  cb.build_search_layout();
  for (int K : {20, 256}) {
    for (bool bounded : {true, false}) {
      models::WeighterConfig cfg;
      cfg.max_candidates = K;
      cfg.bounded_search = bounded;
      EXPECT_EQ(models::effective_config(cb, cfg).energy_weight, 0.4);
      models::Weighter wt;
      wt.prepare(cb, cfg);
      int compared = 0;
      for (int trial = 0; trial < 30; ++trial) {
        const auto w = query_near(cb, (trial * 331) % n, 0.02, rng);
        const double e_t = ue(rng);
        std::vector<double> p(n_pcs), p_ref(n_pcs);
        const auto r = wt.process(w.data(), e_t, nullptr, 0, p.data());
        std::vector<double> h(order);
        dsp::lsf_weights(w.data(), order, h.data());
        double h_mean = 0;
        for (double v : h) h_mean += v / order;
        std::vector<std::pair<double, int32_t>> all(n);
        for (int i = 0; i < n; ++i) {
          double di = 0.4 * h_mean * std::fabs(e_t - cb.energy[i]);
          for (int k = 0; k < order; ++k) di += cb.lsf_weight[k] * h[k] * std::fabs(w[k] - cb.lsf_rad[i * order + k]);
          all[i] = {di, i};
        }
        std::sort(all.begin(), all.end());
        std::vector<int32_t> got(wt.candidates(), wt.candidates() + r.n_candidates);
        expect_k_nearest(all, got, K, cfg, "K " + std::to_string(K) + (bounded ? " bounded" : " full") + " trial " + std::to_string(trial));
        EXPECT_NEAR(r.min_distance, all[0].first, 1e-4 * all[0].first);
        const auto rr = models::reference_weigh(cb, cfg, w.data(), got.data(), static_cast<int64_t>(got.size()), p_ref.data(), e_t);
        if (std::fabs(r.gamma - rr.gamma) < 1e-9) {
          ++compared;
          // float distances, up to 5x larger than unweighted ones here: 5x the unweighted test's 1e-5
          for (int k = 0; k < n_pcs; ++k) EXPECT_NEAR(p[k], p_ref[k], 5e-5) << "K " << K << " trial " << trial;
        }
      }
      EXPECT_GE(compared, 27) << "K " << K << (bounded ? " bounded" : " full");
    }
  }
  // a = 1 and no fitted beta: the unweighted model, bit for bit.
  auto ones = plain;
  ones.lsf_weight.assign(order, 1.0f);
  ones.build_search_layout();
  models::WeighterConfig keep;
  keep.model_energy_weight = false;  // and a caller who set beta keeps it on a fitted model
  EXPECT_EQ(models::effective_config(cb, keep).energy_weight, models::WeighterConfig{}.energy_weight);
  models::Weighter a, b;
  a.prepare(plain, {});
  b.prepare(ones, {});
  for (int trial = 0; trial < 10; ++trial) {
    const auto w = query_near(plain, trial * 97, 0.02, rng);
    std::vector<double> pa(n_pcs), pb(n_pcs);
    const auto ra = a.process(w.data(), -2.0, nullptr, 0, pa.data());
    const auto rb = b.process(w.data(), -2.0, nullptr, 0, pb.data());
    EXPECT_EQ(ra.gamma, rb.gamma);
    EXPECT_EQ(ra.min_distance, rb.min_distance);
    for (int k = 0; k < n_pcs; ++k) EXPECT_EQ(pa[k], pb[k]);
  }
}
