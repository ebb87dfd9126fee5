// LPC and LSF kernels against SPTK 3.9 (levdur, lpc2lsp) and closed forms.
#include <cstdlib>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

extern "C" {
#include <SPTK.h>
}

#include "dsp/analysis.h"
#include "io/files.h"

using namespace speechface;
constexpr double kPi = 3.14159265358979323846;

namespace {
// Random stable all-pole filter of the given order from random reflection coefficients.
std::vector<double> random_stable_lpc(int order, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.95, 0.95);
  std::vector<double> a(order + 1, 0.0), tmp(order + 1);
  a[0] = 1.0;
  for (int i = 1; i <= order; ++i) {
    const double k = u(rng);
    for (int j = 1; j < i; ++j) tmp[j] = a[j] + k * a[i - j];
    for (int j = 1; j < i; ++j) a[j] = tmp[j];
    a[i] = k;
  }
  return a;
}

std::vector<double> autocorr(const std::vector<double>& x, int order) {
  std::vector<double> r(order + 1, 0.0);
  for (int k = 0; k <= order; ++k)
    for (size_t i = k; i < x.size(); ++i) r[k] += x[i] * x[i - k];
  return r;
}

std::vector<double> sptk_lsf_rad(std::vector<double> a, int order) {
  // SPTK wants a[0] = gain; returns LSPs in normalised frequency (cycles/sample, 0..0.5).
  std::vector<double> lsp(order);
  a[0] = 1.0;
  lpc2lsp(a.data(), lsp.data(), order, 1024, 8, 1e-14);
  for (double& v : lsp) v *= 2.0 * kPi;
  return lsp;
}
}  // namespace

// x: utterance utt of the shared data's speakers at 16 kHz; a failure under CI=true when the data is
// missing, else a skip.
#define SPEECH_OR_SKIP(x, utt)                                                                         \
  const std::string x##_wav = std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/" + (utt) + ".wav"; \
  if (!io::file_exists(x##_wav)) {                                                                     \
    if (std::getenv("CI")) FAIL() << "no shared data at " << SPEECHFACE_DATA_DIR << " (CI=true: required)"; \
    GTEST_SKIP() << "no shared data at " << SPEECHFACE_DATA_DIR;                                       \
  }                                                                                                    \
  const std::vector<float> x = io::read_audio(x##_wav, 16000)

TEST(Levinson, MatchesSptkLevdurOnRandomFrames) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int order : {10, 16, 20}) {
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<double> x(480);
      for (double& v : x) v = n(rng);
      for (size_t i = 2; i < x.size(); ++i) x[i] += 1.6 * x[i - 1] - 0.8 * x[i - 2];  // coloured
      auto r = autocorr(x, order);
      std::vector<double> ours(order + 1), sptk(order + 1);
      dsp::levinson_durbin(r.data(), order, ours.data());
      ASSERT_EQ(levdur(r.data(), sptk.data(), order, -1.0), 0);
      for (int k = 1; k <= order; ++k) EXPECT_NEAR(ours[k], sptk[k], 1e-9) << "order " << order << " k " << k;
    }
  }
}

TEST(Levinson, RecoversKnownAr2Filter) {
  // Autocorrelation of the AR(2) process x = 1.2 x[-1] - 0.5 x[-2] + e (Yule-Walker closed form).
  const double a1 = -1.2, a2 = 0.5;
  const double rho1 = -a1 / (1 + a2);
  const double rho2 = -a1 * rho1 - a2;
  const double r[3] = {1.0, rho1, rho2};
  double a[3];
  dsp::levinson_durbin(r, 2, a);
  EXPECT_NEAR(a[1], a1, 1e-12);
  EXPECT_NEAR(a[2], a2, 1e-12);
}

TEST(Lsf, MatchesSptkLpc2lspOnRandomStableFilters) {
  std::mt19937 rng(11);
  for (int order : {8, 10, 15, 16, 20}) {
    for (int trial = 0; trial < 200; ++trial) {
      const auto a = random_stable_lpc(order, rng);
      std::vector<double> ours(order);
      ASSERT_TRUE(dsp::lpc_to_lsf(a.data(), order, ours.data())) << "order " << order << " trial " << trial;
      const auto ref = sptk_lsf_rad(a, order);
      for (int k = 0; k < order; ++k) EXPECT_NEAR(ours[k], ref[k], 2e-6) << "order " << order << " k " << k;
      for (int k = 1; k < order; ++k) EXPECT_LT(ours[k - 1], ours[k]);
    }
  }
}

TEST(Lsf, FlatFilterGivesUniformLsfs) {
  // A(z) = 1: P = 1 + z^-(p+1), Q = 1 - z^-(p+1): roots interleave at k pi / (p+1).
  const int order = 16;
  std::vector<double> a(order + 1, 0.0), lsf(order);
  a[0] = 1.0;
  ASSERT_TRUE(dsp::lpc_to_lsf(a.data(), order, lsf.data()));
  for (int k = 0; k < order; ++k) EXPECT_NEAR(lsf[k], kPi * (k + 1) / (order + 1), 1e-9);
}

TEST(Lsf, WeightsAreInverseNearestGap) {
  // Eq. 5 with w_0 = 0, w_{P+1} = pi, hand-worked.
  const double lsf[3] = {0.5, 0.6, 2.0};
  double h[3];
  dsp::lsf_weights(lsf, 3, h);
  EXPECT_NEAR(h[0], 1.0 / 0.1, 1e-12);
  EXPECT_NEAR(h[1], 1.0 / 0.1, 1e-12);
  EXPECT_NEAR(h[2], 1.0 / (kPi - 2.0), 1e-12);
}

TEST(Analyzer, RealFramesMatchSptkPipeline) {
  // Real speech frames: our analyzer's LPC (before lag window) against SPTK's lpc() on the same
  // pre-emphasised Hamming-windowed samples, then LSFs against lpc2lsp.
  SPEECH_OR_SKIP(x, "CXYFNE01");
  dsp::AnalysisConfig cfg;
  cfg.lag_window_hz = 0.0;
  cfg.white_noise_db = -300.0;
  const int n = cfg.window_samples(), order = cfg.lpc_order;
  int n_checked = 0;
  for (int64_t f = 20; f < cfg.n_frames(static_cast<int64_t>(x.size())) - 2; f += 7) {
    const int64_t s0 = cfg.window_start(f);
    std::vector<double> w(n);
    for (int i = 0; i < n; ++i) {
      const double ham = 0.54 - 0.46 * std::cos(2.0 * kPi * i / (n - 1));
      w[i] = ham * (x[s0 + i] - cfg.preemphasis * x[s0 + i - 1]);
    }
    double energy = 0;
    for (double v : w) energy += v * v;
    if (energy < 1e-6) continue;  // leave silence to the degenerate-frame tests
    std::vector<double> a_sptk(order + 1);
    if (lpc(w.data(), n, a_sptk.data(), order, -1.0) != 0) continue;
    dsp::LsfAnalyzer an;
    an.prepare(cfg);
    std::vector<float> buf(x.begin() + s0 - 1, x.begin() + s0 + n);
    std::vector<double> ours(order);
    double e_db;
    an.analyze(buf.data(), ours.data(), &e_db);
    const auto ref = sptk_lsf_rad(a_sptk, order);
    for (int k = 0; k < order; ++k) EXPECT_NEAR(ours[k], std::max(ref[k], 0.0), 1e-4) << "frame " << f << " k " << k;
    ++n_checked;
  }
  EXPECT_GT(n_checked, 20);
}

TEST(Analyzer, DegenerateFramesGiveFiniteOrderedLsfs) {
  dsp::AnalysisConfig cfg;
  dsp::LsfAnalyzer an;
  an.prepare(cfg);
  const int n = cfg.window_samples() + 1;
  std::vector<std::vector<float>> frames;
  frames.emplace_back(n, 0.0f);                                    // digital silence
  frames.emplace_back(n, 0.5f);                                    // DC
  std::vector<float> tone(n), clip(n), nan_frame(n, 0.1f), tiny(n);
  for (int i = 0; i < n; ++i) {
    tone[i] = 0.5f * static_cast<float>(std::sin(2 * kPi * 440.0 * i / 16000.0));
    clip[i] = std::clamp(4.0f * static_cast<float>(std::sin(2 * kPi * 150.0 * i / 16000.0)), -1.0f, 1.0f);
    tiny[i] = 1e-30f * static_cast<float>((i % 3) - 1);  // denormal-scale noise
  }
  nan_frame[10] = std::nanf("");
  nan_frame[20] = INFINITY;
  frames.push_back(tone);
  frames.push_back(clip);
  frames.push_back(nan_frame);
  frames.push_back(tiny);
  for (size_t i = 0; i < frames.size(); ++i) {
    std::vector<double> lsf(cfg.lpc_order);
    double e;
    an.analyze(frames[i].data(), lsf.data(), &e);
    EXPECT_TRUE(std::isfinite(e)) << "frame kind " << i;
    for (int k = 0; k < cfg.lpc_order; ++k) {
      ASSERT_TRUE(std::isfinite(lsf[k])) << "frame kind " << i;
      EXPECT_GT(lsf[k], 0.0);
      EXPECT_LT(lsf[k], kPi);
      if (k) EXPECT_GE(lsf[k] - lsf[k - 1], cfg.min_lsf_gap_rad - 1e-12) << "frame kind " << i;
    }
  }
}

TEST(Analyzer, FrameClockIsRoundedSixtiethOfASecond) {
  dsp::AnalysisConfig cfg;
  EXPECT_EQ(cfg.frame_centre(0), 0);
  EXPECT_EQ(cfg.frame_centre(1), 267);   // round(266.67)
  EXPECT_EQ(cfg.frame_centre(2), 533);   // round(533.33)
  EXPECT_EQ(cfg.frame_centre(3), 800);
  EXPECT_EQ(cfg.n_frames(16000), 60);    // centres 0 .. 15733
  EXPECT_EQ(cfg.n_frames(1), 1);
  EXPECT_EQ(cfg.window_samples(), 480);  // 30 ms
}

// The seeded root search (one bracket per previous frame's root) against the grid search of a fresh
// analyzer, frame by frame over real speech of each speaker: the same LSFs to 1e-12 rad, the same
// energies bit for bit, and the seeds carry most frames.
TEST(Analyzer, SeededRootSearchEqualsGridSearchOnRealSpeech) {
  dsp::AnalysisConfig cfg;
  const int n = cfg.window_samples(), order = cfg.lpc_order;
  dsp::LsfAnalyzer seeded;
  seeded.prepare(cfg);
  int64_t frames = 0;
  for (const char* utt : {"CXYFNE10", "DPMNE06", "JJWMNE10"}) {
    SPEECH_OR_SKIP(x, utt);
    for (int64_t f = 1; f < cfg.n_frames(static_cast<int64_t>(x.size())) - 2; ++f) {
      const int64_t s0 = cfg.window_start(f) - 1;
      if (s0 < 0 || s0 + n + 1 > static_cast<int64_t>(x.size())) continue;
      std::vector<double> a(order), b(order);
      double ea, eb, la, lb;
      const bool ok_a = seeded.analyze(&x[s0], a.data(), &ea, &la);
      dsp::LsfAnalyzer fresh;  // no seed: the grid
      fresh.prepare(cfg);
      const bool ok_b = fresh.analyze(&x[s0], b.data(), &eb, &lb);
      ASSERT_EQ(ok_a, ok_b) << utt << " frame " << f;
      for (int k = 0; k < order; ++k) ASSERT_NEAR(a[k], b[k], 1e-12) << utt << " frame " << f << " k " << k;
      ASSERT_EQ(ea, eb);
      ASSERT_EQ(la, lb);
      ++frames;
    }
  }
  const auto& s = seeded.seed();
  std::printf("%lld frames: %lld by the seeded search, %lld on the grid\n", static_cast<long long>(frames),
              static_cast<long long>(s.seeded), static_cast<long long>(s.searched));
  EXPECT_GT(frames, 500);
  EXPECT_GT(s.seeded, 0.8 * static_cast<double>(s.seeded + s.searched));  // 88 % when written
}

// The autocorrelation's parallel lags against the plain loop, one lag at a time: the same bits, for
// every order up to the maximum and windows from shorter than a pass to the default's 480 samples.
// At each vector width the CPU runs (4, and 8 with AVX-512).
TEST(Analyzer, AutocorrelationEqualsPlainLoopBitForBit) {
  std::mt19937 rng(17);
  std::normal_distribution<double> g;
  int compared = 0;
  const int widest = dsp::vector_lanes();
  for (int lanes = 4; lanes <= widest; lanes *= 2) {
  dsp::force_vector_lanes(lanes);
  ASSERT_EQ(dsp::vector_lanes(), lanes);
  for (int n : {1, 5, 23, 24, 25, 47, 64, 480, 481}) {
    std::vector<double> f(static_cast<size_t>(n));
    for (double& v : f) v = g(rng) * std::pow(10.0, static_cast<int>(rng() % 7) - 3);
    for (int order = 1; order <= dsp::kMaxLpcOrder; ++order) {
      if (order >= n) continue;
      std::vector<double> r(static_cast<size_t>(order + 1));
      dsp::autocorrelation(f.data(), n, order, r.data());
      for (int k = 0; k <= order; ++k) {
        double want = 0.0;
        for (int i = k; i < n; ++i) want += f[i] * f[i - k];
        ASSERT_EQ(r[k], want) << lanes << " lanes, n " << n << " order " << order << " lag " << k;
        ++compared;
      }
    }
  }
  }
  dsp::force_vector_lanes(0);
  EXPECT_GT(compared, 1000);
}

// The analysis at 4 doubles per vector against 8 (where the CPU has AVX-512; else 4 against itself,
// and the test says so), frame by frame over real speech of each speaker, each a seeded analyzer as
// the pipelines run it: the same LSFs and energies bit for bit. A fused multiply-add in the 8-wide
// build breaks it.
TEST(Analyzer, VectorWidthsGiveTheSameBitsOnRealSpeech) {
  dsp::AnalysisConfig cfg;
  const int n = cfg.window_samples(), order = cfg.lpc_order;
  const int widest = dsp::vector_lanes();
  if (widest == 4) std::printf("this CPU runs 4 lanes only: compared with itself\n");
  int64_t frames = 0, differ = 0;
  for (const char* utt : {"CXYFNE10", "DPMNE06", "JJWMNE10"}) {
    SPEECH_OR_SKIP(x, utt);
    std::vector<std::vector<double>> out[2];
    for (int w = 0; w < 2; ++w) {
      dsp::force_vector_lanes(w == 0 ? 4 : widest);
      dsp::LsfAnalyzer an;
      an.prepare(cfg);
      for (int64_t f = 1; f < cfg.n_frames(static_cast<int64_t>(x.size())) - 2; ++f) {
        const int64_t s0 = cfg.window_start(f) - 1;
        if (s0 < 0 || s0 + n + 1 > static_cast<int64_t>(x.size())) continue;
        std::vector<double> v(order + 2);
        v[order + 1] = an.analyze(&x[s0], v.data(), &v[order], nullptr) ? 1.0 : 0.0;
        out[w].push_back(v);
      }
    }
    dsp::force_vector_lanes(0);
    ASSERT_EQ(out[0].size(), out[1].size());
    for (size_t f = 0; f < out[0].size(); ++f) {
      differ += std::memcmp(out[0][f].data(), out[1][f].data(), out[0][f].size() * sizeof(double)) != 0;
      ++frames;
    }
  }
  EXPECT_GT(frames, 500);
  EXPECT_EQ(differ, 0) << "of " << frames << " frames";
}
