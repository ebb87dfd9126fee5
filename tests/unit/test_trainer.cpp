// Trainer, similarity (Eq. 1-3), context-phone ranking (Eq. 4) on hand-worked synthetic corpora.
#include <gtest/gtest.h>

#include <cmath>

#include "models/synth.h"
#include "models/trainer.h"

using namespace speechface;
using namespace speechface::models;

namespace {
// One 1-D point; phone a holds x = 0, b holds x = 1, c holds x = 3; 12 frames each, order a b c a c b.
TrainUtterance toy_utterance() {
  TrainUtterance u;
  u.name = "toy";
  const char* seq[] = {"a", "b", "c", "a", "c", "b"};
  const double pos[] = {0, 1, 3, 0, 3, 1};
  const int per = 12, n = 6 * per;
  dsp::AnalysisConfig cfg;
  u.features.order = cfg.lpc_order;
  u.features.n_frames = n;
  u.trajectory.dim = 1;
  u.trajectory.n_frames = n;
  for (int t = 0; t < n; ++t) {
    const int ph = t / per;
    for (int k = 0; k < cfg.lpc_order; ++k) u.features.lsf_rad.push_back(0.1 * (k + 1) + 0.01 * ph);
    u.features.energy_db.push_back(-20);
    u.trajectory.values.push_back(pos[ph]);
    u.trajectory.valid.push_back(1);
  }
  for (int j = 0; j < 6; ++j) {
    u.labels.start_s.push_back(j * per / 60.0);
    u.labels.end_s.push_back((j + 1) * per / 60.0);
    u.labels.phone.push_back(seq[j]);
  }
  return u;
}
}  // namespace

TEST(Trainer, SimilarityMatrixFollowsEq1to3) {
  const auto m = train({toy_utterance()}, {"P_x"}, dsp::AnalysisConfig{}, TrainConfig{});
  ASSERT_EQ(m.phones, (std::vector<std::string>{"a", "b", "c"}));
  ASSERT_EQ(m.pca.n_components, 1);
  EXPECT_EQ(m.codebook.n_codewords(), 30);  // 6 phones x 5 codewords
  EXPECT_EQ(m.contexts.size(), 6u);
  // D_ab = 1, D_ac = 3, D_bc = 2; normalised by D_max = 3; S = exp(-10 D / 3).
  auto S = [&](int i, int k) { return m.similarity[i * 3 + k]; };
  EXPECT_NEAR(S(0, 1), std::exp(-10.0 / 3.0), 1e-9);
  EXPECT_NEAR(S(0, 2), std::exp(-10.0), 1e-9);
  EXPECT_NEAR(S(1, 2), std::exp(-20.0 / 3.0), 1e-9);
  EXPECT_NEAR(S(2, 2), 1.0, 1e-12);
  const auto table = similarity_table(m);
  EXPECT_EQ(table[0].closest[0].first, "b");  // a's closest is b
  EXPECT_EQ(table[2].closest[0].first, "b");  // c's closest is b
}

TEST(Trainer, ContextRankingPrefersCentreThenNeighbours) {
  const auto m = train({toy_utterance()}, {"P_x"}, dsp::AnalysisConfig{}, TrainConfig{});
  // Test context "c_a_b" lookalike: centre a, right neighbour c, left neighbour c -> segment 3 (a between c and c).
  ContextPhone test{kNoPhone, 1, 2, 0, 2, 1, kNoPhone};
  const auto cw = context_codewords(m, test, 1, 12.0);
  ASSERT_EQ(cw.size(), 5u);
  for (int32_t i : cw) EXPECT_EQ(m.codebook.segment_of[i], 3);
  // Top-2: both tokens of a.
  const auto cw2 = context_codewords(m, test, 2, 12.0);
  for (int32_t i : cw2) EXPECT_EQ(m.contexts[m.codebook.segment_of[i]][kContext], 0);
}

TEST(Trainer, AutomaticSegmentsWithoutLabels) {
  auto u = toy_utterance();
  u.labels = {};
  const auto m = train({u}, {"P_x"}, dsp::AnalysisConfig{}, TrainConfig{});
  EXPECT_FALSE(m.has_labels());
  EXPECT_EQ(m.info.segmentation, "fixed-5");
  // 14 full 5-frame segments (one codeword per frame) + a 2-frame tail whose 5 uniformly spaced
  // codewords repeat its frames.
  EXPECT_EQ(m.codebook.n_codewords(), 14 * 5 + 5);
}

TEST(Trainer, TextAssistedSynthesisRestrictsToTheLabelledPhone) {
  const auto u = toy_utterance();
  const auto m = train({u}, {"P_x"}, dsp::AnalysisConfig{}, TrainConfig{});
  SynthConfig cfg;
  cfg.smoother = dsp::SmootherKind::kNone;
  cfg.top_n = 1;
  const auto r = synthesize(m, u.features, &u.labels, cfg);
  // Each frame restricted to its own phone token's codewords: the pose is that phone's position.
  const double pos[] = {0, 1, 3, 0, 3, 1};
  for (int t = 0; t < r.n_frames; ++t) EXPECT_NEAR(r.points[t], pos[t / 12], 1e-5) << "frame " << t;
}

TEST(Trainer, RejectsEmptyCorpus) {
  EXPECT_THROW(train({}, {"P_x"}, dsp::AnalysisConfig{}, TrainConfig{}), std::invalid_argument);
}

TEST(Phones, CanonicalSymbols) {
  EXPECT_EQ(canonical_phone("AH0"), "AH");
  EXPECT_EQ(canonical_phone("ER1"), "ER");
  EXPECT_EQ(canonical_phone("sp"), "sil");
  EXPECT_EQ(canonical_phone("<p:>"), "sil");
  EXPECT_EQ(canonical_phone("a:"), "a:");  // SAMPA untouched
  EXPECT_EQ(canonical_phone("I"), "I");
}
