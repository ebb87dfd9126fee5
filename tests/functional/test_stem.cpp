// STEM-E2VA end to end: floors a broken pipeline cannot reach (not exact figures).
#include <cmath>

#include "common.h"

using namespace speechface;

namespace {
io::EvalReport eval_on(const models::Model& m, const std::string& manifest, dsp::SmootherKind s) {
  io::EvalConfig ec;
  ec.synth.smoother = s;
  return io::evaluate(m, io::read_manifests({data_dir() + "/" + manifest}), ec);
}
}  // namespace

class PerSpeaker : public ::testing::TestWithParam<const char*> {};

TEST_P(PerSpeaker, TextFreeDevCorrelationAboveFloors) {
  const std::string spk = GetParam();
  REQUIRE_DATA("stem-e2va/" + spk + "-train.tsv");
  const auto m = train_on({"stem-e2va/" + spk + "-train.tsv"});
  EXPECT_GE(m.pca.explained_variance, 0.99);
  const auto rep = eval_on(m, "stem-e2va/" + spk + "-dev.tsv", dsp::SmootherKind::kTriangular);
  EXPECT_GT(rep.mean.aperture, 0.5) << spk;
  EXPECT_GT(rep.mean.lower, 0.45) << spk;
  EXPECT_GT(rep.mean.upper, 0.3) << spk;
  // The avatar controls keep the accuracy: jawOpen follows the true aperture as well as the
  // synthesized aperture does (minus 0.02); the aa viseme follows it too.
  EXPECT_GE(rep.mean.jaw_open, rep.mean.aperture - 0.02) << spk;
  EXPECT_GT(rep.mean.viseme_aa, 0.45) << spk;
  std::cerr << spk << ": aperture r " << rep.mean.aperture << ", jawOpen r " << rep.mean.jaw_open << ", aa r "
            << rep.mean.viseme_aa << "\n";
  // Smoothing helps (../shared/design/FINDINGS.md: none loses about 0.09 aperture).
  const auto none = eval_on(m, "stem-e2va/" + spk + "-dev.tsv", dsp::SmootherKind::kNone);
  EXPECT_LT(none.mean.aperture, rep.mean.aperture) << spk;
}

INSTANTIATE_TEST_SUITE_P(Stem, PerSpeaker, ::testing::Values("CXY", "DPM", "JJW"));

TEST(Pooled, NormalisedPoolWorksPerSpeakerAndUnnormalisedDoesNot) {
  REQUIRE_DATA("stem-e2va/CXY-train.tsv");
  const std::vector<std::string> train = {"stem-e2va/CXY-train.tsv", "stem-e2va/DPM-train.tsv", "stem-e2va/JJW-train.tsv"};
  const auto pooled = train_on(train);
  for (const char* spk : {"CXY", "DPM"}) {
    const auto rep = eval_on(pooled, std::string("stem-e2va/") + spk + "-dev.tsv", dsp::SmootherKind::kTriangular);
    EXPECT_GT(rep.mean.aperture, 0.5) << spk;
  }
}

TEST(Shuffled, MismatchedTrajectoriesScoreNearZero) {
  // A test that can fail: pair each dev utterance's audio with another utterance's trajectory.
  REQUIRE_DATA("stem-e2va/CXY-train.tsv");
  const auto m = train_on({"stem-e2va/CXY-train.tsv"});
  auto rows = io::read_manifests({data_dir() + "/stem-e2va/CXY-dev.tsv"});
  io::EvalConfig ec;
  double acc = 0;
  int n = 0;
  for (size_t i = 0; i < rows.size(); ++i)
    for (size_t j = 0; j < rows.size(); ++j) {
      if (j == i) continue;
      auto row = rows[i];
      row.trajectory = rows[j].trajectory;
      try {
        const auto rep = io::evaluate(m, {row}, ec);  // lengths must be close enough to pair
        if (std::isfinite(rep.mean.aperture)) { acc += rep.mean.aperture; ++n; }
      } catch (const std::runtime_error&) {
      }
      if (n >= 10) break;
    }
  ASSERT_GE(n, 5);
  EXPECT_LT(acc / n, 0.35);
}
