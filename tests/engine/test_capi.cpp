// The C API (include/speechface/speechface.h) as an embedder uses it: frames independent of how the
// audio is cut into blocks and when frames are popped (a property over random schedules, at 16,
// 44.1 and 48 kHz); bad arguments give NULL / -1 and a message naming what is wrong; the stream
// resampler against soxr (an independent resampler).
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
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
  std::vector<speechface_frame> frames;
  speechface_stats stats{};
};

// Pushes x in blocks drawn from [1, max_block], popping after a random number of pushes.
Result run(const speechface_model* model, const std::vector<float>& x, double rate, uint32_t seed, size_t max_block) {
  Result r;
  speechface_stream* s = speechface_stream_create(model, rate, nullptr);
  EXPECT_NE(s, nullptr) << speechface_last_error();
  if (!s) return r;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> block(1, max_block);
  std::uniform_int_distribution<int> pops_after(1, 6);
  speechface_frame f;
  f.struct_size = sizeof f;
  int until_pop = pops_after(rng);
  for (size_t i = 0; i < x.size();) {
    const size_t n = std::min(block(rng), x.size() - i);
    EXPECT_EQ(speechface_stream_push(s, x.data() + i, n), 0);
    i += n;
    if (--until_pop == 0) {
      while (speechface_stream_pop(s, &f) == 1) r.frames.push_back(f);
      until_pop = pops_after(rng);
    }
  }
  speechface_stream_finish(s);
  while (speechface_stream_pop(s, &f) == 1) r.frames.push_back(f);
  r.stats.struct_size = sizeof r.stats;
  EXPECT_EQ(speechface_stream_stats(s, &r.stats), 0);
  speechface_stream_destroy(s);
  return r;
}
}  // namespace

TEST(CApi, RandomBlockSizesAndPopTimesGiveIdenticalFrames) {
  speechface_model* model = speechface_model_builtin();
  ASSERT_NE(model, nullptr) << speechface_last_error();
  for (double rate : {16000.0, 44100.0, 48000.0}) {
    const auto x = speech(rate);
    const Result ref = run(model, x, rate, 1, 256);
    ASSERT_GT(ref.frames.size(), 150u) << rate;
    EXPECT_EQ(ref.stats.audio_blocks_dropped, 0u);
    EXPECT_EQ(ref.stats.frames_out, ref.frames.size());
    for (uint32_t seed = 2; seed < 6; ++seed) {
      const Result other = run(model, x, rate, seed, seed % 2 ? 7 : 3000);
      ASSERT_EQ(other.frames.size(), ref.frames.size()) << rate << " Hz, seed " << seed;
      for (size_t t = 0; t < ref.frames.size(); ++t) {
        const auto &a = ref.frames[t], &b = other.frames[t];
        ASSERT_EQ(a.index, b.index);
        ASSERT_EQ(a.n_coords, b.n_coords);
        for (int d = 0; d < a.n_coords; ++d) ASSERT_EQ(a.points[d], b.points[d]) << rate << " Hz frame " << t;
        for (int c = 0; c < SPEECHFACE_NUM_CONTROLS; ++c) ASSERT_EQ(a.controls[c], b.controls[c]);
        ASSERT_EQ(a.aperture_mm, b.aperture_mm);
      }
    }
    // Frames are the 60 Hz poses 0, 1, 2, ... with pose time n / 60.
    for (size_t t = 0; t < ref.frames.size(); ++t) {
      ASSERT_EQ(ref.frames[t].index, static_cast<int64_t>(t));
      ASSERT_DOUBLE_EQ(ref.frames[t].pose_time_s, t / 60.0);
    }
  }
  speechface_model_free(model);
}

TEST(CApi, ModelNamesControlsAndBudget) {
  speechface::Model m = speechface::Model::builtin();
  EXPECT_EQ(m.n_coords(), 21);
  EXPECT_EQ(m.coord_name(0), "UL_x");
  EXPECT_EQ(m.coord_name(21), "");
  EXPECT_TRUE(m.supports(SPEECHFACE_JAW_OPEN));
  EXPECT_STREQ(speechface_control_name(SPEECHFACE_JAW_OPEN, SPEECHFACE_NAMES_ARKIT), "jawOpen");
  EXPECT_STREQ(speechface_control_name(SPEECHFACE_VISEME_AA, SPEECHFACE_NAMES_VRM1), "aa");
  EXPECT_STREQ(speechface_control_name(SPEECHFACE_VISEME_OU, SPEECHFACE_NAMES_VRM0), "U");
  EXPECT_STREQ(speechface_control_name(SPEECHFACE_MOUTH_UPPER_UP_RIGHT, SPEECHFACE_NAMES_ARKIT), "mouthUpperUpRight");
  speechface::Stream s16(m, 16000), s48(m, 48000);
  // half window 15 ms + smoother 33.3 ms + compute; at 48 kHz also the resampler's delay
  EXPECT_GT(s16.latency_budget_ms(), 48.3);
  EXPECT_LT(s16.latency_budget_ms(), 52.0);
  EXPECT_GT(s48.latency_budget_ms(), s16.latency_budget_ms() + 1.0);
  EXPECT_LT(s48.latency_budget_ms(), s16.latency_budget_ms() + 10.0);
  EXPECT_FALSE(s16.pop().has_value()) << "nothing pushed, nothing popped";
  speechface_options o;
  o.struct_size = sizeof o;
  speechface_options_default(&o);
  o.controls = 0;
  speechface::Stream bare(m, 16000, &o);
  std::vector<float> x(16000, 0.0f);
  bare.push(x.data(), x.size());
  const auto f = bare.pop();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->has_controls, 0);
  EXPECT_STRNE(speechface_version(), "");
}

TEST(CApi, BadArgumentsAreNamedNeverFatal) {
  EXPECT_EQ(speechface_model_load("/nonexistent/model.sfm"), nullptr);
  EXPECT_NE(std::string(speechface_last_error()).find("/nonexistent/model.sfm"), std::string::npos) << speechface_last_error();
  const std::string bad = ::testing::TempDir() + "/capi-bad.sfm";
  std::ofstream(bad) << "not a model";
  EXPECT_EQ(speechface_model_load(bad.c_str()), nullptr);
  EXPECT_NE(std::string(speechface_last_error()).find("not a model file"), std::string::npos) << speechface_last_error();
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_MODEL_FILE);
  EXPECT_STREQ(speechface_strerror(SPEECHFACE_ERROR_MODEL_FILE), "bad model file");
  EXPECT_STREQ(speechface_strerror(12345), "unknown error code");
  std::remove(bad.c_str());
  EXPECT_EQ(speechface_model_load(nullptr), nullptr);
  speechface_model* m = speechface_model_builtin();
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(speechface_stream_create(nullptr, 16000, nullptr), nullptr);
  for (double rate : {0.0, 7999.0, 192001.0, static_cast<double>(NAN), -48000.0}) {
    EXPECT_EQ(speechface_stream_create(m, rate, nullptr), nullptr) << rate;
    EXPECT_NE(std::string(speechface_last_error()).find("outside 8000..192000"), std::string::npos) << speechface_last_error();
  }
  speechface_options o;
  o.struct_size = sizeof o;
  speechface_options_default(&o);
  o.struct_size = 0;  // never set
  EXPECT_EQ(speechface_stream_create(m, 16000, &o), nullptr);
  EXPECT_NE(std::string(speechface_last_error()).find("struct_size"), std::string::npos) << speechface_last_error();
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  o.struct_size = sizeof o;
  speechface_options_default(&o);
  o.smoother_ms = 0;
  EXPECT_EQ(speechface_stream_create(m, 16000, &o), nullptr);
  speechface_stream* s = speechface_stream_create(m, 16000, nullptr);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(speechface_stream_push(nullptr, nullptr, 0), -1);
  EXPECT_EQ(speechface_stream_push(s, nullptr, 10), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_frame f;
  f.struct_size = 0;  // never set
  EXPECT_EQ(speechface_stream_pop(s, &f), -1);
  EXPECT_NE(std::string(speechface_last_error()).find("struct_size"), std::string::npos);
  EXPECT_EQ(speechface_stream_pop(s, nullptr), -1);
  std::vector<float> nan_audio(4000, NAN);
  EXPECT_EQ(speechface_stream_push(s, nan_audio.data(), nan_audio.size()), 0);
  f.struct_size = sizeof f;
  int n = 0;
  while (speechface_stream_pop(s, &f) == 1) {
    ++n;
    for (int d = 0; d < f.n_coords; ++d) ASSERT_TRUE(std::isfinite(f.points[d])) << "NaN input is treated as silence";
  }
  EXPECT_GT(n, 5);
  speechface_stream_finish(s);
  EXPECT_EQ(speechface_stream_push(s, nan_audio.data(), 10), -1) << "no push after finish";
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_STATE);
  EXPECT_NE(std::string(speechface_last_error()).find("after speechface_stream_finish"), std::string::npos);
  speechface_stats st;
  st.struct_size = 0;
  EXPECT_EQ(speechface_stream_stats(s, &st), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  st.struct_size = sizeof st;
  EXPECT_EQ(speechface_stream_stats(s, &st), 0);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_OK) << "a successful call leaves no old error behind";
  EXPECT_STREQ(speechface_last_error(), "");
  EXPECT_EQ(speechface_stream_stats(nullptr, &st), -1);
  EXPECT_EQ(speechface_stream_finish(nullptr), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_stream_destroy(s);
  speechface_stream_destroy(nullptr);
  speechface_model_free(m);
  speechface_model_free(nullptr);
}

// The stream resampler against soxr's offline high-quality conversion of the same real speech, with
// the reported delay skipped. speexdsp (22.05 kHz) agrees to -70 dB of the signal (quality 5 gave -48
// dB and cost 0.08 aperture r at 48 kHz; quality 8 gives -77 dB). dsp::Decimator (44.1 and 48 kHz)
// differs only where it is designed to, above 7.2 kHz: -67 dB over the full band (its own tests,
// tests/unit/test_decimator.cpp, hold it to -80 dB below 6 kHz). The stream's output does not depend on
// how its input is chunked.
TEST(StreamResampler, AgreesWithSoxrAndIgnoresChunking) {
  for (double rate : {44100.0, 48000.0, 22050.0}) {
    const auto x = speech(rate);
    const auto ref = speechface::io::resample(x, rate, 16000);
    speechface::engine::StreamResampler a(rate, 16000, 512), b(rate, 16000, 512);
    EXPECT_GT(a.delay_s(), 0.0);
    EXPECT_LT(a.delay_s(), 0.01) << "a low-latency filter";
    EXPECT_EQ(a.decimates(), rate != 22050.0) << rate;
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
    EXPECT_LT(db, a.decimates() ? -62.0 : -70.0) << rate << " Hz: stream and soxr resamplers disagree";
  }
}

// An offline caller (a batch job, a game baking lip-sync, the browser build): a queue large enough for
// the burst, 30 s of audio in one push, then pop until 0: every one of the 1800 frames, none dropped.
TEST(CApi, ThirtySecondBurstInOnePushGivesEveryFrame) {
  speechface_model* model = speechface_model_builtin();
  ASSERT_NE(model, nullptr) << speechface_last_error();
  for (double rate : {8000.0, 16000.0, 44100.0, 48000.0}) {
    speechface_options o;
    o.struct_size = sizeof o;
    speechface_options_default(&o);
    o.queue_blocks = 65536;  // the documented maximum: the queue holds the burst
    speechface_stream* s = speechface_stream_create(model, rate, &o);
    ASSERT_NE(s, nullptr) << speechface_last_error();
    std::vector<float> x(static_cast<size_t>(30.0 * rate));
    for (size_t i = 0; i < x.size(); ++i)
      x[i] = std::fmod(i / rate, 1.0) < 0.7 ? 0.3f * static_cast<float>(std::sin(2 * M_PI * 150 * i / rate)) : 0.0f;
    EXPECT_EQ(speechface_stream_push(s, x.data(), x.size()), 0) << rate << " Hz: the burst was dropped";
    EXPECT_EQ(speechface_stream_finish(s), 0);
    speechface_frame f;
    f.struct_size = sizeof f;
    int64_t n = 0;
    while (speechface_stream_pop(s, &f) == 1) {
      ASSERT_EQ(f.index, n) << rate << " Hz";
      ++n;
    }
    speechface_stats st;
    st.struct_size = sizeof st;
    ASSERT_EQ(speechface_stream_stats(s, &st), 0);
    EXPECT_EQ(n, 1800) << rate << " Hz";
    EXPECT_EQ(st.audio_blocks_dropped, 0u) << rate << " Hz";
    EXPECT_EQ(st.frames_out, 1800u) << rate << " Hz";
    speechface_stream_destroy(s);
  }
  speechface_model_free(model);
}

// Versioned structs, as a caller built against an older header (a struct that ends earlier) or a
// newer one (a struct with fields this library does not know) sees them: the library reads and
// writes only the fields that fit, and never past struct_size.
namespace {
struct OldOptions {  // speechface_options without queue_blocks, as an older header had it
  uint32_t struct_size;
  int32_t max_candidates;
  double smoother_ms;
  int32_t controls;
  double speech_threshold_db;
};
struct NewFrame {  // a frame from a newer header: a field after ours
  speechface_frame known;
  double future_field;
};
}  // namespace

TEST(CApi, OlderAndNewerStructsGetTheFieldsThatFit) {
  speechface_model* m = speechface_model_builtin();
  ASSERT_NE(m, nullptr);
  OldOptions old{};
  old.struct_size = sizeof old;
  speechface_options_default(reinterpret_cast<speechface_options*>(&old));
  EXPECT_EQ(old.max_candidates, 20);
  EXPECT_EQ(old.smoother_ms, 100.0);
  old.controls = 0;
  speechface_stream* s = speechface_stream_create(m, 16000, reinterpret_cast<const speechface_options*>(&old));
  ASSERT_NE(s, nullptr) << speechface_last_error();  // queue_blocks: the default
  std::vector<float> x(16000);
  for (size_t i = 0; i < x.size(); ++i) x[i] = 0.3f * static_cast<float>(std::sin(2 * M_PI * 150 * i / 16000.0));
  ASSERT_EQ(speechface_stream_push(s, x.data(), x.size()), 0);
  // An older, smaller frame: only the fields before `points` fit (struct_size up to pcs' end).
  const size_t head = offsetof(speechface_frame, points);
  std::vector<unsigned char> small(sizeof(speechface_frame) + 16, 0xAB);
  auto* f = reinterpret_cast<speechface_frame*>(small.data());
  f->struct_size = static_cast<uint32_t>(head);
  ASSERT_EQ(speechface_stream_pop(s, f), 1) << speechface_last_error();
  EXPECT_EQ(f->index, 0);
  EXPECT_GT(f->n_pcs, 0);
  for (size_t i = head; i < small.size(); ++i) ASSERT_EQ(small[i], 0xAB) << "wrote past struct_size at byte " << i;
  NewFrame big;
  std::memset(&big, 0xCD, sizeof big);
  big.known.struct_size = sizeof big;
  ASSERT_EQ(speechface_stream_pop(s, &big.known), 1);
  EXPECT_EQ(big.known.index, 1);
  EXPECT_EQ(big.known.has_controls, 0) << "old options' controls = 0 was read";
  EXPECT_EQ(big.known.n_coords, 21);
  EXPECT_EQ(big.known.n_pcs, f->n_pcs);
  unsigned char after[sizeof(double)];
  std::memset(after, 0xCD, sizeof after);
  EXPECT_EQ(std::memcmp(&big.future_field, after, sizeof after), 0) << "a field this library does not know was written";
  // Stats, older: frames_out only.
  struct OldStats {
    uint32_t struct_size;
    uint64_t frames_out;
  } os{sizeof(OldStats), 0};
  ASSERT_EQ(speechface_stream_stats(s, reinterpret_cast<speechface_stats*>(&os)), 0);
  EXPECT_EQ(os.frames_out, 2u);
  speechface_stream_destroy(s);
  speechface_model_free(m);
}

// A model from bytes (the browser build fetches its model): the built-in file's bytes give the
// built-in model's frames exactly; a truncated copy is refused with the name the caller gave.
TEST(CApi, ModelFromBytesEqualsTheFileAndRefusesATruncatedCopy) {
  std::ifstream in(std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm", std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  speechface_model* from_bytes = speechface_model_load_memory(bytes.data(), bytes.size(), "stem-pooled.sfm (fetched)");
  ASSERT_NE(from_bytes, nullptr) << speechface_last_error();
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_OK);
  speechface_model* builtin = speechface_model_builtin();
  const auto x = speech(16000);
  const auto a = run(from_bytes, x, 16000, 7, 300), b = run(builtin, x, 16000, 7, 300);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  ASSERT_GT(a.frames.size(), 100u);
  for (size_t i = 0; i < a.frames.size(); ++i)
    ASSERT_EQ(std::memcmp(a.frames[i].points, b.frames[i].points, sizeof a.frames[i].points), 0) << "frame " << i;
  EXPECT_EQ(speechface_model_load_memory(bytes.data(), bytes.size() / 2, "half.sfm"), nullptr);
  EXPECT_NE(std::string(speechface_last_error()).find("half.sfm"), std::string::npos) << speechface_last_error();
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_MODEL_FILE);
  EXPECT_EQ(speechface_model_load_memory(nullptr, 10, nullptr), nullptr);
  EXPECT_NE(std::string(speechface_last_error()).find("bytes is NULL"), std::string::npos) << speechface_last_error();
  speechface_model_free(from_bytes);
  speechface_model_free(builtin);
}

// options.low_latency (0.4.0) is the low-latency preset: with the built-in model's handle a stream
// runs its 20 ms twin with the held triangle, frame for frame what the twin's file gives, and its
// budget is one frame (16.7 ms) and 5 ms (half of the 10 ms shorter window) below the default's. A
// 0.3.0 options struct (without the field) keeps the default.
TEST(CApi, LowLatencyOptionIsThePreset) {
  speechface_model* builtin = speechface_model_builtin();
  speechface_model* twin = speechface_model_load(SPEECHFACE_SOURCE_DIR "/models/builtin/stem-pooled-20ms.sfm");
  ASSERT_NE(builtin, nullptr);
  ASSERT_NE(twin, nullptr) << speechface_last_error();
  speechface_options o;
  o.struct_size = sizeof o;
  speechface_options_default(&o);
  EXPECT_EQ(o.low_latency, 0);
  speechface_options ll = o;
  ll.low_latency = 1;
  speechface_options v030 = ll;  // the struct as 0.3.0's header had it: low_latency not in it
  v030.struct_size = offsetof(speechface_options, low_latency);
  const auto x = speech(48000);
  auto frames = [&](const speechface_model* m, const speechface_options* opt, double* budget_ms) {
    speechface_stream* s = speechface_stream_create(m, 48000, opt);
    EXPECT_NE(s, nullptr) << speechface_last_error();
    std::vector<speechface_frame> out;
    if (!s) return out;
    *budget_ms = speechface_stream_latency_budget_ms(s);
    EXPECT_EQ(speechface_stream_push(s, x.data(), x.size()), 0);
    speechface_stream_finish(s);
    speechface_frame f;
    f.struct_size = sizeof f;
    while (speechface_stream_pop(s, &f) == 1) out.push_back(f);
    speechface_stream_destroy(s);
    return out;
  };
  double b_default = 0, b_low = 0, b_twin = 0, b_old = 0;
  const auto def = frames(builtin, &o, &b_default), low = frames(builtin, &ll, &b_low), own = frames(twin, &ll, &b_twin),
             old = frames(builtin, &v030, &b_old);
  ASSERT_GT(low.size(), 150u);
  ASSERT_EQ(low.size(), own.size());
  ASSERT_EQ(low.size(), def.size());
  double moved_mm = 0;
  for (size_t t = 0; t < low.size(); ++t) {
    for (int d = 0; d < low[t].n_coords; ++d) {
      ASSERT_EQ(low[t].points[d], own[t].points[d]) << "frame " << t;
      moved_mm = std::max(moved_mm, std::fabs(low[t].points[d] - def[t].points[d]));
    }
    ASSERT_EQ(old[t].aperture_mm, def[t].aperture_mm) << "a 0.3.0 struct gets the default";
  }
  EXPECT_GT(moved_mm, 0.1) << "the preset changes the frames";
  // (each budget holds its own stream's compute, timed at creation: up to ~1 ms under sanitizers)
  EXPECT_NEAR(b_default - b_low, 1000.0 / 60 + 5.0, 1.5);
  EXPECT_NEAR(b_twin, b_low, 1.5);
  EXPECT_NEAR(b_old, b_default, 1.5);
  speechface_model_free(twin);
  speechface_model_free(builtin);
}
