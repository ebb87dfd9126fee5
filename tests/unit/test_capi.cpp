// The C API (include/speechface/speechface.h) as an embedder uses it: frames independent of how the
// audio is cut into blocks and when frames are popped (a property over random schedules, at 16,
// 44.1 and 48 kHz); bad arguments give NULL / -1 and a message naming what is wrong; the stream
// resampler against soxr (an independent resampler).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <vector>

#include "engine/resampler.h"
#include "io/files.h"
#include "speechface/speechface.h"
#include "speechface/speechface.hpp"

namespace {
std::vector<float> speech(double rate) {
  const std::string wav = std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/CXYFNE11.wav";
  if (speechface::io::file_exists(wav)) return speechface::io::read_audio(wav, static_cast<int>(rate));
  std::vector<float> x(static_cast<size_t>(2.5 * rate));  // no data: a buzz with pauses
  for (size_t i = 0; i < x.size(); ++i)
    x[i] = std::fmod(i / rate, 1.0) < 0.7 ? 0.3f * static_cast<float>(std::sin(2 * M_PI * 150 * i / rate)) : 0.0f;
  return x;
}

struct Result {
  std::vector<sf_frame> frames;
  sf_stats stats{};
};

// Pushes x in blocks drawn from [1, max_block], popping after a random number of pushes.
Result run(const sf_model* model, const std::vector<float>& x, double rate, uint32_t seed, size_t max_block) {
  Result r;
  sf_stream* s = sf_stream_create(model, rate, nullptr);
  EXPECT_NE(s, nullptr) << sf_last_error();
  if (!s) return r;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> block(1, max_block);
  std::uniform_int_distribution<int> pops_after(1, 6);
  sf_frame f;
  f.struct_size = sizeof f;
  int until_pop = pops_after(rng);
  for (size_t i = 0; i < x.size();) {
    const size_t n = std::min(block(rng), x.size() - i);
    EXPECT_EQ(sf_stream_push(s, x.data() + i, n), 0);
    i += n;
    if (--until_pop == 0) {
      while (sf_stream_pop(s, &f) == 1) r.frames.push_back(f);
      until_pop = pops_after(rng);
    }
  }
  sf_stream_finish(s);
  while (sf_stream_pop(s, &f) == 1) r.frames.push_back(f);
  r.stats.struct_size = sizeof r.stats;
  EXPECT_EQ(sf_stream_stats(s, &r.stats), 0);
  sf_stream_destroy(s);
  return r;
}
}  // namespace

TEST(CApi, RandomBlockSizesAndPopTimesGiveIdenticalFrames) {
  sf_model* model = sf_model_builtin();
  ASSERT_NE(model, nullptr) << sf_last_error();
  for (double rate : {16000.0, 44100.0, 48000.0}) {
    const auto x = speech(rate);
    const Result ref = run(model, x, rate, 1, 256);
    ASSERT_GT(ref.frames.size(), 150u) << rate;
    EXPECT_EQ(ref.stats.audio_blocks_dropped, 0u);
    EXPECT_EQ(ref.stats.frames_dropped, 0u);
    EXPECT_EQ(ref.stats.frames_out, ref.frames.size());
    for (uint32_t seed = 2; seed < 6; ++seed) {
      const Result other = run(model, x, rate, seed, seed % 2 ? 7 : 3000);
      ASSERT_EQ(other.frames.size(), ref.frames.size()) << rate << " Hz, seed " << seed;
      for (size_t t = 0; t < ref.frames.size(); ++t) {
        const auto &a = ref.frames[t], &b = other.frames[t];
        ASSERT_EQ(a.index, b.index);
        ASSERT_EQ(a.n_coords, b.n_coords);
        for (int d = 0; d < a.n_coords; ++d) ASSERT_EQ(a.points[d], b.points[d]) << rate << " Hz frame " << t;
        for (int c = 0; c < SF_NUM_CONTROLS; ++c) ASSERT_EQ(a.controls[c], b.controls[c]);
        ASSERT_EQ(a.aperture_mm, b.aperture_mm);
      }
    }
    // Frames are the 60 Hz poses 0, 1, 2, ... with pose time n / 60.
    for (size_t t = 0; t < ref.frames.size(); ++t) {
      ASSERT_EQ(ref.frames[t].index, static_cast<int64_t>(t));
      ASSERT_DOUBLE_EQ(ref.frames[t].pose_time_s, t / 60.0);
    }
  }
  sf_model_free(model);
}

TEST(CApi, ModelNamesControlsAndBudget) {
  speechface::Model m = speechface::Model::builtin();
  EXPECT_EQ(m.n_coords(), 21);
  EXPECT_EQ(m.coord_name(0), "UL_x");
  EXPECT_EQ(m.coord_name(21), "");
  EXPECT_TRUE(m.supports(SF_JAW_OPEN));
  EXPECT_STREQ(sf_control_name(SF_JAW_OPEN, SF_NAMES_ARKIT), "jawOpen");
  EXPECT_STREQ(sf_control_name(SF_VISEME_AA, SF_NAMES_VRM1), "aa");
  EXPECT_STREQ(sf_control_name(SF_VISEME_OU, SF_NAMES_VRM0), "U");
  EXPECT_STREQ(sf_control_name(SF_MOUTH_UPPER_UP_RIGHT, SF_NAMES_ARKIT), "mouthUpperUpRight");
  speechface::Stream s16(m, 16000), s48(m, 48000);
  // half window 15 ms + smoother 33.3 ms + compute; at 48 kHz also the resampler's delay
  EXPECT_GT(s16.latency_budget_ms(), 48.3);
  EXPECT_LT(s16.latency_budget_ms(), 52.0);
  EXPECT_GT(s48.latency_budget_ms(), s16.latency_budget_ms() + 1.0);
  EXPECT_LT(s48.latency_budget_ms(), s16.latency_budget_ms() + 10.0);
  EXPECT_FALSE(s16.pop().has_value()) << "nothing pushed, nothing popped";
  sf_options o;
  sf_options_default(&o);
  o.controls = 0;
  speechface::Stream bare(m, 16000, &o);
  std::vector<float> x(16000, 0.0f);
  bare.push(x.data(), x.size());
  const auto f = bare.pop();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->has_controls, 0);
  EXPECT_STRNE(sf_version(), "");
}

TEST(CApi, BadArgumentsAreNamedNeverFatal) {
  EXPECT_EQ(sf_model_load("/nonexistent/model.sfm"), nullptr);
  EXPECT_NE(std::string(sf_last_error()).find("/nonexistent/model.sfm"), std::string::npos) << sf_last_error();
  const std::string bad = ::testing::TempDir() + "/capi-bad.sfm";
  std::ofstream(bad) << "not a model";
  EXPECT_EQ(sf_model_load(bad.c_str()), nullptr);
  EXPECT_NE(std::string(sf_last_error()).find("not a model file"), std::string::npos) << sf_last_error();
  std::remove(bad.c_str());
  EXPECT_EQ(sf_model_load(nullptr), nullptr);
  sf_model* m = sf_model_builtin();
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(sf_stream_create(nullptr, 16000, nullptr), nullptr);
  for (double rate : {0.0, 7999.0, 192001.0, static_cast<double>(NAN), -48000.0}) {
    EXPECT_EQ(sf_stream_create(m, rate, nullptr), nullptr) << rate;
    EXPECT_NE(std::string(sf_last_error()).find("outside 8000..192000"), std::string::npos) << sf_last_error();
  }
  sf_options o;
  sf_options_default(&o);
  o.struct_size = 4;
  EXPECT_EQ(sf_stream_create(m, 16000, &o), nullptr);
  EXPECT_NE(std::string(sf_last_error()).find("struct_size"), std::string::npos) << sf_last_error();
  sf_options_default(&o);
  o.smoother_ms = 0;
  EXPECT_EQ(sf_stream_create(m, 16000, &o), nullptr);
  sf_stream* s = sf_stream_create(m, 16000, nullptr);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(sf_stream_push(nullptr, nullptr, 0), -1);
  EXPECT_EQ(sf_stream_push(s, nullptr, 10), -1);
  sf_frame f;
  f.struct_size = 8;  // an older, smaller frame than this library writes
  EXPECT_EQ(sf_stream_pop(s, &f), -1);
  EXPECT_NE(std::string(sf_last_error()).find("struct_size"), std::string::npos);
  EXPECT_EQ(sf_stream_pop(s, nullptr), -1);
  std::vector<float> nan_audio(4000, NAN);
  EXPECT_EQ(sf_stream_push(s, nan_audio.data(), nan_audio.size()), 0);
  f.struct_size = sizeof f;
  int n = 0;
  while (sf_stream_pop(s, &f) == 1) {
    ++n;
    for (int d = 0; d < f.n_coords; ++d) ASSERT_TRUE(std::isfinite(f.points[d])) << "NaN input is treated as silence";
  }
  EXPECT_GT(n, 5);
  sf_stream_finish(s);
  EXPECT_EQ(sf_stream_push(s, nan_audio.data(), 10), -1) << "no push after finish";
  sf_stream_destroy(s);
  sf_stream_destroy(nullptr);
  sf_model_free(m);
  sf_model_free(nullptr);
}

// The stream resampler (speexdsp) against soxr's offline high-quality conversion of the same real
// speech: after the reported delay, the two agree to within -70 dB of the signal (quality 5 gave -48 dB
// and cost 0.08 aperture r at 48 kHz; quality 8 gives -77 dB) over the band the
// analysis uses; the stream's output does not depend on how its input is chunked.
TEST(StreamResampler, AgreesWithSoxrAndIgnoresChunking) {
  for (double rate : {44100.0, 48000.0, 22050.0}) {
    const auto x = speech(rate);
    const auto ref = speechface::io::resample(x, rate, 16000);
    speechface::engine::StreamResampler a(rate, 16000, 512), b(rate, 16000, 512);
    EXPECT_GT(a.delay_s(), 0.0);
    EXPECT_LT(a.delay_s(), 0.01) << "a low-latency filter";
    std::vector<float> ya, yb;
    for (size_t i = 0; i < x.size(); i += 512) {
      const size_t n = a.process(x.data() + i, std::min<size_t>(512, x.size() - i));
      ya.insert(ya.end(), a.out(), a.out() + n);
    }
    ya.insert(ya.end(), a.out(), a.out() + a.drain());
    std::mt19937 rng(3);
    for (size_t i = 0; i < x.size();) {
      const size_t k = std::min<size_t>(1 + rng() % 300, x.size() - i);
      const size_t n = b.process(x.data() + i, k);
      yb.insert(yb.end(), b.out(), b.out() + n);
      i += k;
    }
    yb.insert(yb.end(), b.out(), b.out() + b.drain());
    ASSERT_EQ(ya.size(), yb.size()) << rate;
    for (size_t i = 0; i < ya.size(); ++i) ASSERT_EQ(ya[i], yb[i]) << rate << " Hz sample " << i;
    EXPECT_NEAR(static_cast<double>(ya.size()), static_cast<double>(ref.size()), 0.01 * ref.size() + 2) << rate;
    double err = 0, sig = 0;
    const size_t n = std::min(ya.size(), ref.size());
    for (size_t i = 100; i + 100 < n; ++i) {  // output sample i is input time i / 16000 (delay skipped)
      err += (ya[i] - ref[i]) * (ya[i] - ref[i]);
      sig += ref[i] * ref[i];
    }
    const double db = 10 * std::log10(err / sig);
    std::cerr << rate << " Hz: stream resampler vs soxr " << db << " dB, delay " << 1000 * a.delay_s() << " ms\n";
    EXPECT_LT(db, -70.0) << rate << " Hz: stream and soxr resamplers disagree";
  }
}
