// The outside latency measurement's rule (io/loopback.h), checked against the real analyser: for a
// burst train analysed offline, frames "emitted" a known delay after their pose time must measure
// as that delay, whatever the bursts' positions relative to the 60 Hz frame grid.
#include <gtest/gtest.h>

#include <cmath>

#include "dsp/analysis.h"
#include "io/loopback.h"

using namespace speechface;

namespace {
// Frames of an offline analysis, emitted `delay_s` after their pose (centre) time.
std::vector<io::ProbeFrame> frames_of(const io::BurstTrain& t, double delay_s, double t0_s) {
  dsp::AnalysisConfig cfg;
  const auto feat = dsp::analyze_signal(t.samples, cfg);
  std::vector<io::ProbeFrame> out;
  for (int64_t n = 0; n < feat.n_frames; ++n)
    out.push_back({n, t0_s + static_cast<double>(cfg.frame_centre(n)) / cfg.sample_rate_hz + delay_s, feat.energy_db[n]});
  return out;
}
std::vector<double> onsets_of(const io::BurstTrain& t, double t0_s) {
  std::vector<double> out;
  for (auto s : t.onsets) out.push_back(t0_s + static_cast<double>(s) / t.rate_hz);
  return out;
}
}  // namespace

TEST(Loopback, BurstTrainIsReproducibleAndSpaced) {
  const auto a = io::make_burst_train(16000, 50, 7), b = io::make_burst_train(16000, 50, 7), c = io::make_burst_train(16000, 50, 8);
  EXPECT_EQ(a.samples, b.samples);
  EXPECT_NE(a.onsets, c.onsets);
  ASSERT_EQ(a.onsets.size(), 50u);
  for (size_t i = 1; i < a.onsets.size(); ++i) {
    const double gap = static_cast<double>(a.onsets[i] - a.onsets[i - 1]) / 16000;
    EXPECT_GE(gap, 0.4 - 1e-3);
    EXPECT_LE(gap, 0.8 + 1e-3);
  }
  EXPECT_EQ(a.samples[static_cast<size_t>(a.onsets[0]) - 40], 0.0f) << "silence before a burst";
  EXPECT_THROW(io::make_burst_train(16000, 0, 1), std::invalid_argument);
}

TEST(Loopback, HammingWeightShareClosedForm) {
  // Against a direct sum over a 480-sample Hamming window (30 ms at 16 kHz).
  const int W = 480;
  double total = 0;
  std::vector<double> w2(W);
  for (int k = 0; k < W; ++k) total += w2[k] = std::pow(0.54 - 0.46 * std::cos(2 * M_PI * (k + 0.5) / W), 2);
  for (int tau = -240; tau <= 240; tau += 30) {
    double past = 0;
    for (int k = W / 2 - tau; k < W; ++k) past += k >= 0 ? w2[k] : 0;
    EXPECT_NEAR(io::window_weight_past_onset(tau / 16000.0, 0.030), past / total, 2e-3) << tau;
  }
  EXPECT_NEAR(io::window_weight_past_onset(0, 0.030), 0.5, 1e-12);
}

TEST(Loopback, PoseCentreRuleRecoversAKnownDelay) {
  for (double delay_ms : {20.0, 57.3, 91.0}) {
    const auto train = io::make_burst_train(16000, 60, 3);
    const double t0 = 1000.0;
    const auto r = io::measure_burst_latency(onsets_of(train, t0), frames_of(train, delay_ms / 1000, t0), 0.030, train.burst_s);
    EXPECT_EQ(r.detected, 60);
    double worst = 0;
    for (double v : r.latency_ms) worst = std::max(worst, std::fabs(v - delay_ms));
    // Bursts fall anywhere on the 16.7 ms frame grid; the rule leaves under a millisecond.
    EXPECT_LT(worst, 1.2) << delay_ms << " ms: p50 " << r.p50_ms << " min " << r.min_ms << " max " << r.max_ms;
    EXPECT_NEAR(r.p50_ms, delay_ms, 0.6);
    std::cerr << delay_ms << " ms measured as p50 " << r.p50_ms << ", " << r.min_ms << " .. " << r.max_ms << "\n";
  }
}

TEST(Loopback, MissingOnsetsAndSilenceAreUndetected) {
  const auto train = io::make_burst_train(16000, 10, 3);
  auto on = onsets_of(train, 0);
  on[3] = std::nan("");
  auto frames = frames_of(train, 0.05, 0);
  for (auto& f : frames) f.energy_db = -100;  // the engine heard nothing
  const auto r = io::measure_burst_latency(on, frames, 0.030, train.burst_s);
  EXPECT_EQ(r.bursts, 10);
  EXPECT_EQ(r.detected, 0);
  const auto r2 = io::measure_burst_latency(on, frames_of(train, 0.05, 0), 0.030, train.burst_s);
  EXPECT_EQ(r2.detected, 9) << "the burst that was never played is not counted as detected";
}
