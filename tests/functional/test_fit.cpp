// models/fit (Eq. 5's per-LSF weights a_k and beta, fitted across training speakers) on its own, on
// real speakers' utterances: the search keeps only what raises the inner cross-speaker r, its shrink
// is the power it says, its count of evaluations is the search's, and what it cannot fit is named.
#include <cmath>
#include <stdexcept>

#include "common.h"
#include "models/fit.h"

using namespace speechface;

namespace {
// The first n training utterances of each speaker, in the columns common to them.
struct Speakers {
  std::vector<std::vector<models::TrainUtterance>> utts;
  std::vector<std::string> columns;
  io::CorpusConfig cc;
  std::vector<std::vector<const models::TrainUtterance*>> ptrs() const {
    std::vector<std::vector<const models::TrainUtterance*>> out;
    for (const auto& s : utts) {
      out.emplace_back();
      for (const auto& u : s) out.back().push_back(&u);
    }
    return out;
  }
};

Speakers load_speakers(const std::vector<std::string>& names, size_t n) {
  Speakers sp;
  std::vector<std::vector<io::ManifestRow>> rows;
  std::vector<io::ManifestRow> all;
  for (const auto& name : names) {
    auto r = io::read_manifests({data_dir() + "/stem-e2va/" + name + "-train.tsv"});
    r.resize(std::min(r.size(), n));
    all.insert(all.end(), r.begin(), r.end());
    rows.push_back(r);
  }
  sp.columns = io::common_columns(all);
  for (const auto& r : rows) {
    sp.utts.emplace_back();
    for (const auto& row : r) sp.utts.back().push_back(io::load_utterance(row, sp.columns, sp.cc));
  }
  return sp;
}

models::FitConfig small_fit(double shrink = 1.0) {
  models::FitConfig c;
  c.rounds = 1;
  c.shortlist = 60;
  c.shrink = shrink;
  return c;
}
}  // namespace

TEST(Fit, KeepsOnlyWhatRaisesTheCrossSpeakerR) {
  REQUIRE_DATA("stem-e2va/CXY-train.tsv");
  const auto sp = load_speakers({"CXY", "DPM", "JJW"}, 6);
  models::TrainConfig tc;
  const auto r = models::fit_eq5_weights(sp.ptrs(), sp.columns, sp.cc.analysis, tc, small_fit());
  ASSERT_EQ(r.lsf_weight.size(), static_cast<size_t>(sp.cc.analysis.lpc_order));
  for (float a : r.lsf_weight) {
    EXPECT_TRUE(std::isfinite(a) && a > 0.0f) << a;
    // Each coordinate moved by whole steps of x0.6 or x1.6 (one round): a is 0.6^i 1.6^j, i + j <= 1 here.
    const double l = std::log(a);
    const bool on_grid = std::fabs(l) < 1e-6 || std::fabs(l - std::log(0.6)) < 1e-5 || std::fabs(l - std::log(1.6)) < 1e-5;
    EXPECT_TRUE(on_grid) << "a_k " << a << " is not a step of the search";
  }
  EXPECT_GE(r.r_after, r.r_before) << "the search kept a step that lowered r";
  EXPECT_GT(r.r_before, 0.2) << "the inner cross-speaker r with a = 1 (real speakers' lips correlate)";
  EXPECT_LT(r.r_after, 1.0);
  // One evaluation at the start, then both steps (down, up) of each coordinate: the LSFs' and beta.
  EXPECT_EQ(r.evaluations, 1 + 2 * (sp.cc.analysis.lpc_order + 1));
  EXPECT_TRUE(std::isfinite(r.energy_weight) && r.energy_weight >= 0.0);

  // shrink 0.5: the same search, each a_k its square root (halfway to 1 in log terms).
  const auto h = models::fit_eq5_weights(sp.ptrs(), sp.columns, sp.cc.analysis, tc, small_fit(0.5));
  ASSERT_EQ(h.lsf_weight.size(), r.lsf_weight.size());
  for (size_t k = 0; k < r.lsf_weight.size(); ++k) EXPECT_NEAR(h.lsf_weight[k], std::sqrt(r.lsf_weight[k]), 1e-5) << k;
  EXPECT_DOUBLE_EQ(h.energy_weight, r.energy_weight) << "beta is kept as fitted";
  EXPECT_EQ(h.evaluations, r.evaluations + 1) << "the shrunk weights are scored once more";
  EXPECT_DOUBLE_EQ(h.r_before, r.r_before);
}

TEST(Fit, OneSpeakerOrNoLipsIsNamed) {
  REQUIRE_DATA("stem-e2va/CXY-train.tsv");
  const auto sp = load_speakers({"CXY", "DPM"}, 2);
  models::TrainConfig tc;
  auto one = sp.ptrs();
  one.resize(1);
  try {
    models::fit_eq5_weights(one, sp.columns, sp.cc.analysis, tc, small_fit());
    FAIL() << "one speaker was fitted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("speaker"), std::string::npos) << e.what();
  }
  std::vector<std::string> renamed = sp.columns;
  for (auto& c : renamed)
    if (c.rfind("UL", 0) == 0 || c.rfind("LL", 0) == 0) c = "X" + c;
  try {
    models::fit_eq5_weights(sp.ptrs(), renamed, sp.cc.analysis, tc, small_fit());
    FAIL() << "a corpus without lip columns was fitted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("UL"), std::string::npos) << e.what();
  }
}
