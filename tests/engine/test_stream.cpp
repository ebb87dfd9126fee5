// engine::Stream itself, on one thread as its contract has it (zlib's next_in: a push is read in place
// by next()), and the low-latency preset resolved in one place: a real utterance pushed whole, in
// uneven pieces and through the queued stream gives the same frames bit for bit; a push is refused
// until read; the preset finds the built-in's twin through the model; the C API's one-thread
// process() equals its push/pop.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "engine/queue.h"
#include "engine/queued_stream.h"
#include "engine/stream.h"
#include "io/files.h"
#include "models/model.h"
#include "speechface/speechface.h"

using namespace speechface;

namespace {
const std::string kAudio = std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/CXYFNE10.wav";

struct Pose {
  int64_t index;
  std::vector<double> points;
  std::vector<float> controls;
  bool operator==(const Pose& o) const { return index == o.index && points == o.points && controls == o.controls; }
};

Pose pose_of(const engine::FaceFrame& f) {
  return {f.index, std::vector<double>(f.points, f.points + f.n_dims), std::vector<float>(f.controls, f.controls + models::kNumControls)};
}

// The utterance into a Stream in pushes of the sizes `sizes` cycles through (0: one push of it all).
std::vector<Pose> run_direct(const models::Model& model, const engine::StreamConfig& cfg, const std::vector<float>& x, double rate,
                             const std::vector<size_t>& sizes) {
  engine::Stream s(model, cfg, rate);
  std::vector<Pose> out;
  size_t k = 0;
  for (size_t pos = 0; pos < x.size(); ++k) {
    const size_t n = sizes.empty() ? x.size() : std::min(sizes[k % sizes.size()], x.size() - pos);
    EXPECT_TRUE(s.push(x.data() + pos, n, engine::steady_now_s()));
    pos += n;
    while (const engine::FaceFrame* f = s.next()) out.push_back(pose_of(*f));
    EXPECT_TRUE(s.input_read());
  }
  s.end_input();
  while (const engine::FaceFrame* f = s.next()) out.push_back(pose_of(*f));
  EXPECT_TRUE(s.done());
  return out;
}

std::vector<Pose> run_queued(const models::Model& model, const engine::StreamConfig& cfg, const std::vector<float>& x, double rate) {
  engine::QueuedStreamConfig qc;
  qc.queue_blocks = 1 << 14;
  engine::QueuedStream s(model, cfg, rate, qc);
  std::vector<Pose> out;
  for (size_t pos = 0; pos < x.size(); pos += 256) EXPECT_TRUE(s.push(x.data() + pos, std::min<size_t>(256, x.size() - pos), engine::steady_now_s()));
  s.end_input();
  while (!s.done())
    while (const engine::FaceFrame* f = s.next()) out.push_back(pose_of(*f));
  EXPECT_EQ(s.stats().frames_out, out.size());
  return out;
}
}  // namespace

TEST(Stream, AnyPushSizesAndTheQueueGiveTheSameFrames) {
  const auto& model = models::builtin_model();
  for (const double rate : {16000.0, 48000.0}) {
    SCOPED_TRACE(rate);
    const auto x = io::read_audio(kAudio, static_cast<int>(rate));
    const engine::StreamConfig cfg;
    const auto whole = run_direct(model, cfg, x, rate, {});
    const auto frames_expected = model.analysis.n_frames(static_cast<int64_t>(std::llround(x.size() * 16000.0 / rate)));
    ASSERT_NEAR(static_cast<double>(whole.size()), static_cast<double>(frames_expected), 1.0);
    std::mt19937 rng(7);
    std::vector<size_t> uneven;
    for (int i = 0; i < 50; ++i) uneven.push_back(1 + rng() % 3000);
    EXPECT_TRUE(run_direct(model, cfg, x, rate, uneven) == whole) << "uneven pushes";
    EXPECT_TRUE(run_direct(model, cfg, x, rate, {1, 7, 513}) == whole) << "tiny pushes";
    EXPECT_TRUE(run_queued(model, cfg, x, rate) == whole) << "through the queue";
  }
}

TEST(Stream, APushIsRefusedUntilReadAndAfterTheEnd) {
  const auto& model = models::builtin_model();
  engine::Stream s(model, {}, 16000);
  std::vector<float> x(16000, 0.01f);
  EXPECT_EQ(s.samples_to_next_frame(), model.analysis.window_samples() + model.analysis.window_start(0));
  ASSERT_TRUE(s.push(x.data(), x.size(), engine::steady_now_s()));
  EXPECT_FALSE(s.input_read());
  EXPECT_FALSE(s.push(x.data(), x.size(), engine::steady_now_s())) << "a second push before the first is read";
  int n = 0;
  while (s.next()) ++n;
  EXPECT_TRUE(s.input_read());
  EXPECT_GT(n, 50);
  EXPECT_GT(s.samples_to_next_frame(), 0);
  EXPECT_LE(s.samples_to_next_frame(), 16000 / 60 + 1);
  EXPECT_FALSE(s.push(nullptr, 5, 0.0)) << "NULL samples";
  s.end_input();
  EXPECT_FALSE(s.push(x.data(), 10, engine::steady_now_s())) << "after end_input";
  while (s.next()) ++n;
  EXPECT_TRUE(s.done());
  EXPECT_EQ(static_cast<int64_t>(n), model.analysis.n_frames(16000));
  EXPECT_EQ(s.stats().frames_out, static_cast<uint64_t>(n));
}

// One place resolves the preset; the built-in model knows its twin, a model file has none (it keeps
// its window, the held triangle still applies), and the C API's streams get what the engine resolves.
TEST(Stream, LowLatencyPresetFindsTheTwinThroughTheModel) {
  const auto& builtin = models::builtin_model();
  ASSERT_NE(builtin.low_latency_twin, nullptr);
  EXPECT_EQ(builtin.low_latency_twin, &models::builtin_model(true));
  EXPECT_DOUBLE_EQ(builtin.low_latency_twin->analysis.window_ms, 20.0);
  const engine::StreamConfig cfg;
  const auto p = engine::resolve_preset(builtin, cfg, true);
  EXPECT_EQ(p.model, builtin.low_latency_twin);
  EXPECT_EQ(p.config.smoother, dsp::SmootherKind::kHeldTriangular);
  const auto d = engine::resolve_preset(builtin, cfg, false);
  EXPECT_EQ(d.model, &builtin);
  EXPECT_EQ(d.config.smoother, dsp::SmootherKind::kCausalTriangular);
  const auto file = models::load_model(std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm");
  EXPECT_EQ(file.low_latency_twin, nullptr);
  const auto f = engine::resolve_preset(file, cfg, true);
  EXPECT_EQ(f.model, &file);
  EXPECT_EQ(f.config.smoother, dsp::SmootherKind::kHeldTriangular);

  // The budgets: the engine's preset stream, the C API's option, and the default 21.7 ms apart.
  const engine::Stream ll(*p.model, p.config, 48000), def(builtin, cfg, 48000);
  speechface_model* m = speechface_model_builtin();
  speechface_options o = SPEECHFACE_OPTIONS_INIT;
  o.low_latency = 1;
  speechface_stream* s = speechface_stream_create(m, 48000, &o);
  ASSERT_NE(s, nullptr) << speechface_last_error();
  const double budget_ms = speechface_stream_latency_budget_ms(s);
  const auto b_ll = ll.latency_budget(), b_def = def.latency_budget();
  EXPECT_NEAR(budget_ms, 1000.0 * b_ll.total_s(), 0.5);  // compute is timed per stream
  EXPECT_NEAR(1000.0 * (b_def.total_s() - b_ll.total_s()), 21.7, 0.5);
  speechface_stream_destroy(s);
  // A loaded model given the twin file gets the twin's window through the C API too.
  speechface_model* loaded = speechface_model_load((std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm").c_str());
  speechface_model* twin = speechface_model_load((std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled-20ms.sfm").c_str());
  ASSERT_NE(loaded, nullptr);
  ASSERT_NE(twin, nullptr);
  s = speechface_stream_create(loaded, 48000, &o);
  const double without_ms = speechface_stream_latency_budget_ms(s);
  speechface_stream_destroy(s);
  EXPECT_EQ(speechface_model_set_low_latency_twin(loaded, loaded), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  EXPECT_EQ(speechface_model_set_low_latency_twin(m, twin), -1) << "the built-in has its own";
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_STATE);
  ASSERT_EQ(speechface_model_set_low_latency_twin(loaded, twin), 0) << speechface_last_error();
  s = speechface_stream_create(loaded, 48000, &o);
  EXPECT_NEAR(without_ms - speechface_stream_latency_budget_ms(s), 5.0, 0.5) << "the 20 ms window: 5 ms sooner";
  EXPECT_NEAR(speechface_stream_latency_budget_ms(s), budget_ms, 0.5);
  speechface_stream_destroy(s);
  speechface_model_free(loaded);  // frees the twin with it
  speechface_model_free(m);
}

namespace {
std::vector<speechface_frame> capi_frames(speechface_model* m, double rate, const std::vector<float>& x, bool process, size_t piece) {
  speechface_options o = SPEECHFACE_OPTIONS_INIT;
  o.queue_blocks = 1 << 16;
  speechface_stream* s = speechface_stream_create(m, rate, &o);
  EXPECT_NE(s, nullptr) << speechface_last_error();
  std::vector<speechface_frame> out;
  std::vector<speechface_frame> buf(static_cast<size_t>(speechface_stream_max_frames(s, piece)) + 64);
  for (auto& f : buf) f.struct_size = sizeof f;
  for (size_t pos = 0; pos < x.size(); pos += piece) {
    const size_t n = std::min(piece, x.size() - pos);
    if (process) {
      const int k = speechface_stream_process(s, x.data() + pos, n, buf.data(), buf.size());
      EXPECT_GE(k, 0) << speechface_last_error();
      out.insert(out.end(), buf.begin(), buf.begin() + std::max(k, 0));
    } else {
      EXPECT_EQ(speechface_stream_push(s, x.data() + pos, n), 0);
    }
  }
  EXPECT_EQ(speechface_stream_finish(s), 0);
  if (process) {
    const int k = speechface_stream_process(s, nullptr, 0, buf.data(), buf.size());
    EXPECT_GE(k, 0) << speechface_last_error();
    EXPECT_LE(k, speechface_stream_max_frames(s, 0));
    out.insert(out.end(), buf.begin(), buf.begin() + std::max(k, 0));
  } else {
    speechface_frame f;
    f.struct_size = sizeof f;
    while (speechface_stream_pop(s, &f) == 1) out.push_back(f);
  }
  speechface_stats st;
  st.struct_size = sizeof st;
  EXPECT_EQ(speechface_stream_stats(s, &st), 0);
  EXPECT_EQ(st.frames_out, out.size());
  speechface_stream_destroy(s);
  return out;
}
}  // namespace

TEST(CApi, ProcessOnOneThreadEqualsPushAndPop) {
  speechface_model* m = speechface_model_builtin();
  for (const double rate : {16000.0, 44100.0, 48000.0}) {
    SCOPED_TRACE(rate);
    const auto x = io::read_audio(kAudio, static_cast<int>(rate));
    const auto queued = capi_frames(m, rate, x, false, 480);
    ASSERT_GT(queued.size(), 100u);
    for (const size_t piece : {size_t{128}, size_t{480}, size_t{4096}, x.size()}) {
      const auto direct = capi_frames(m, rate, x, true, piece);
      ASSERT_EQ(direct.size(), queued.size()) << "pieces of " << piece;
      for (size_t t = 0; t < direct.size(); ++t) {
        ASSERT_EQ(direct[t].index, static_cast<int64_t>(t));
        ASSERT_EQ(std::memcmp(direct[t].points, queued[t].points, sizeof(double) * static_cast<size_t>(direct[t].n_coords)), 0) << t;
        ASSERT_EQ(std::memcmp(direct[t].controls, queued[t].controls, sizeof direct[t].controls), 0) << t;
      }
    }
  }
  speechface_model_free(m);
}

TEST(CApi, ProcessRefusesTooFewFramesAndMixedContracts) {
  speechface_model* m = speechface_model_builtin();
  speechface_stream* s = speechface_stream_create(m, 48000, nullptr);
  std::vector<float> x(48000, 0.01f);
  std::vector<speechface_frame> buf(4);
  for (auto& f : buf) f.struct_size = sizeof f;
  const int need = speechface_stream_max_frames(s, x.size());
  EXPECT_GE(need, 60);
  EXPECT_LE(need, 64);
  EXPECT_EQ(speechface_stream_process(s, x.data(), x.size(), buf.data(), buf.size()), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  EXPECT_NE(std::string(speechface_last_error()).find("speechface_stream_max_frames"), std::string::npos) << speechface_last_error();
  buf.resize(static_cast<size_t>(need));
  for (auto& f : buf) f.struct_size = sizeof f;
  EXPECT_GT(speechface_stream_process(s, x.data(), x.size(), buf.data(), buf.size()), 50);
  EXPECT_EQ(speechface_stream_push(s, x.data(), 10), -1) << "push on a stream used with process";
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_STATE);
  speechface_frame f;
  f.struct_size = sizeof f;
  EXPECT_EQ(speechface_stream_pop(s, &f), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_STATE);
  EXPECT_EQ(speechface_stream_process(s, nullptr, 5, buf.data(), buf.size()), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_stream_destroy(s);
  s = speechface_stream_create(m, 48000, nullptr);
  EXPECT_EQ(speechface_stream_push(s, x.data(), 480), 0);
  EXPECT_EQ(speechface_stream_process(s, x.data(), 480, buf.data(), buf.size()), -1) << "process on a stream used with push";
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_STATE);
  speechface_stream_destroy(s);
  EXPECT_EQ(speechface_stream_max_frames(nullptr, 10), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_model_free(m);
}

// One rule for errors: a function that fails returns -1 (or NULL) and sets the code.
TEST(CApi, OptionsInitIsTheDefaultsAndNullModelsFailOneWay) {
  speechface_options a = SPEECHFACE_OPTIONS_INIT, b;
  std::memset(&b, 0x5a, sizeof b);
  b.struct_size = sizeof b;
  speechface_options_default(&b);
  EXPECT_EQ(a.struct_size, sizeof a);
  EXPECT_EQ(a.max_candidates, b.max_candidates);
  EXPECT_EQ(a.smoother_ms, b.smoother_ms);
  EXPECT_EQ(a.controls, b.controls);
  EXPECT_EQ(a.speech_threshold_db, b.speech_threshold_db);
  EXPECT_EQ(a.queue_blocks, b.queue_blocks);
  EXPECT_EQ(a.low_latency, b.low_latency);
  const engine::StreamConfig c;
  EXPECT_EQ(a.max_candidates, c.weighter.max_candidates);
  EXPECT_EQ(a.smoother_ms, c.triangle_ms);
  EXPECT_EQ(a.speech_threshold_db, c.speech_threshold_db);
  EXPECT_EQ(static_cast<size_t>(a.queue_blocks), engine::QueuedStreamConfig{}.queue_blocks);
  EXPECT_EQ(speechface_model_supports_control(nullptr, 0), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_model* m = speechface_model_builtin();
  EXPECT_EQ(speechface_model_supports_control(m, SPEECHFACE_NUM_CONTROLS), -1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  EXPECT_EQ(speechface_model_supports_control(m, SPEECHFACE_JAW_OPEN), 1);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_OK);
  EXPECT_EQ(speechface_stream_latency_budget_ms(nullptr), -1.0);
  EXPECT_EQ(speechface_last_error_code(), SPEECHFACE_ERROR_ARGUMENT);
  speechface_model_free(m);
}
