// Labelled fixtures: train and synthesize with and without labels end to end (2-D and 3-D,
// 16 and 24 kHz, missing frames). Too small for accuracy claims: behaviour only.
#include <cmath>

#include "common.h"
#include "models/synth.h"

using namespace speechface;

class Fixture : public ::testing::TestWithParam<const char*> {};

TEST_P(Fixture, TrainsAndSynthesizesWithAndWithoutLabels) {
  const std::string set = GetParam();
  const std::string manifest = std::string("fixtures/") + set + (set == "hprc" ? "/labelled.tsv" : "/manifest.tsv");
  REQUIRE_DATA(manifest);
  const auto m = train_on({manifest});
  ASSERT_TRUE(m.has_labels()) << set;
  ASSERT_TRUE(m.codebook.has_energy()) << "the energy term is trained";
  EXPECT_GE(m.phones.size(), 3u);  // xrmb's sentence has only sil, s, a
  const auto rows = io::read_manifests({data_dir() + "/" + manifest});
  io::CorpusConfig cc;
  const auto u = io::load_utterance(rows[0], m.point_columns, cc);
  models::SynthConfig sc;
  const auto free = models::synthesize(m, u.features, nullptr, sc);
  const auto text = models::synthesize(m, u.features, &u.labels, sc);
  ASSERT_EQ(free.n_frames, u.features.n_frames);
  ASSERT_EQ(text.n_frames, u.features.n_frames);
  for (double v : text.points) ASSERT_TRUE(std::isfinite(v));
  for (double v : free.points) ASSERT_TRUE(std::isfinite(v));
  // Text-assisted synthesis (Eq. 4) runs with the energy term: it changes the frames, and stays finite.
  models::SynthConfig no_energy = sc;
  no_energy.weighter.energy_weight = 0.0;
  const auto text0 = models::synthesize(m, u.features, &u.labels, no_energy);
  EXPECT_NE(text0.pcs, text.pcs) << set << ": the energy term did nothing in the text-assisted search";
  // Resynthesising a training utterance with its own labels follows the true lips closely.
  io::EvalConfig ec;
  ec.text = true;
  const auto rep = io::evaluate(m, {rows[0]}, ec);
  EXPECT_GT(rep.mean.whole, 0.5) << set;
}

INSTANTIATE_TEST_SUITE_P(Labelled, Fixture, ::testing::Values("hprc", "emu", "mocha", "xrmb"));

TEST(Fixtures, MixedSensorSetsKeepCommonColumns) {
  REQUIRE_DATA("fixtures/hprc/manifest.tsv");
  const auto rows = io::read_manifests({data_dir() + "/fixtures/hprc/manifest.tsv"});
  const auto cols = io::common_columns(rows);
  EXPECT_EQ(std::find(cols.begin(), cols.end(), "ML_x"), cols.end());
  EXPECT_NE(std::find(cols.begin(), cols.end(), "UL_z"), cols.end());
  // One unlabelled utterance: the model is text-free (automatic segments).
  const auto m = train_on({"fixtures/hprc/manifest.tsv"});
  EXPECT_FALSE(m.has_labels());
}

TEST(Fixtures, XrmbMissingFramesAreMaskedNotInvented) {
  REQUIRE_DATA("fixtures/xrmb/manifest.tsv");
  const auto rows = io::read_manifests({data_dir() + "/fixtures/xrmb/manifest.tsv"});
  const auto cols = io::common_columns(rows);
  io::CorpusConfig cc;
  const auto u = io::load_utterance(rows[0], cols, cc);
  EXPECT_FALSE(u.trajectory.valid[0]);  // the first 41 ms are untracked
  EXPECT_GT(u.trajectory.n_valid(), u.trajectory.n_frames / 2);
}
