// Live streams without a device (LiveSession on its own threads, streams one thread runs in turn as
// serve's loops do, the C API across two threads): real-time sections allocate nothing, a stalled
// sink never stalls analysis (drops are counted, shutdown works), streams sharing a thread's weigher
// scratch equal streams alone. (The network sinks' tests are beside the sinks: tests/io.)
#include <gtest/gtest.h>
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <fstream>
#include <functional>
#include <chrono>
#include <cmath>
#include <thread>

#include "engine/session.h"
#include "speechface/speechface.h"
#include "io/capture.h"
#include "io/playback.h"
#include "io/frame_text.h"
#include "io/sinks.h"
#include "models/model.h"

using namespace speechface;

// ---- allocation counting: global operator new / malloc replaced in this test binary ----
namespace {
thread_local int t_rt_depth = 0;
std::atomic<uint64_t> g_rt_allocs{0}, g_rt_sections{0};
void probe(bool enter) {
  if (enter) {
    ++t_rt_depth;
    g_rt_sections.fetch_add(1, std::memory_order_relaxed);
  } else {
    --t_rt_depth;
  }
}
inline void note_alloc() {
  if (t_rt_depth > 0) {
    g_rt_allocs.fetch_add(1, std::memory_order_relaxed);
    if (std::getenv("SF_ALLOC_TRAP")) __builtin_trap();  // debugging: run under gdb to see where
  }
}
}  // namespace

// Sanitizer builds keep their own allocator (replacing malloc with __libc_malloc would bypass it):
// there the allocation test is skipped.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SF_COUNT_ALLOCATIONS 0
#else
#define SF_COUNT_ALLOCATIONS 1
extern "C" void* __libc_malloc(size_t);
extern "C" void* __libc_calloc(size_t, size_t);
extern "C" void* __libc_realloc(void*, size_t);
extern "C" void* malloc(size_t n) {
  note_alloc();
  return __libc_malloc(n);
}
extern "C" void* calloc(size_t a, size_t b) {
  note_alloc();
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, size_t n) {
  note_alloc();
  return __libc_realloc(p, n);
}
void* operator new(size_t n) {
  note_alloc();
  void* p = __libc_malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { free(p); }
void operator delete[](void* p) noexcept { free(p); }
void operator delete(void* p, size_t) noexcept { free(p); }
void operator delete[](void* p, size_t) noexcept { free(p); }
#endif


namespace {
const std::string kModel = std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm";

std::vector<float> test_speech(double seconds, double rate = 16000) {
  // A vowel-like buzz with a moving formant and pauses: exercises speech and silence frames.
  std::vector<float> x(static_cast<size_t>(seconds * rate));
  double phase = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double t = i / rate;
    const bool on = std::fmod(t, 1.0) < 0.7;
    phase += 2 * M_PI * (120 + 20 * std::sin(2 * M_PI * 0.5 * t)) / rate;
    double v = 0;
    for (int h = 1; h < 30; ++h) v += std::sin(h * phase) / h * std::exp(-std::pow((h * 120 - 700 - 300 * std::sin(t)) / 400.0, 2));
    x[i] = on ? static_cast<float>(0.3 * v) : 0.0f;
  }
  return x;
}

class CountingSink final : public engine::FrameSink {
 public:
  explicit CountingSink(double stall_s = 0) : stall_s_(stall_s) {}
  void begin(const engine::FrameLayout&) override {}
  bool write(const engine::FaceFrame& f) override {
    if (stall_s_ > 0) std::this_thread::sleep_for(std::chrono::duration<double>(stall_s_));
    if (f.index != last_ + 1) ++gaps;
    last_ = f.index;
    ++n;
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "test"; }
  uint64_t n = 0, gaps = 0;

 private:
  double stall_s_;
  int64_t last_ = -1;
};
}  // namespace

namespace {
// A session over samples in memory: paced like a device, or as fast as the stream takes them.
engine::SessionOutcome run_session(const models::Model& model, engine::SessionConfig sc, const std::vector<float>& x, double rate,
                                   bool paced, engine::FrameSink& sink, const std::function<void()>& before_run = {}) {
  sc.device = false;
  engine::LiveSession session(model, sc, [&](engine::BlockQueue& q) { return io::open_memory_source(x, rate, paced, 256, q, "test"); }, sink);
  if (before_run) before_run();
  return session.run(nullptr);
}
}  // namespace

TEST(Live, RealTimeSectionsAllocateNothing) {
  if (!SF_COUNT_ALLOCATIONS) GTEST_SKIP() << "sanitizer build: malloc is not replaced, allocations not counted";
  const auto model = models::load_model(kModel);
  CountingSink sink;
  engine::SessionConfig sc;
  sc.stream.rt_probe = &probe;
  run_session(model, sc, test_speech(3.0), 16000, false, sink, [] {
    g_rt_allocs = 0;
    g_rt_sections = 0;
  });
  EXPECT_GT(g_rt_sections.load(), 180u + 180u);  // ~188 blocks pushed + 180 frames analysed
  EXPECT_EQ(g_rt_allocs.load(), 0u) << "allocations inside the audio callback / per-frame analysis";
  EXPECT_EQ(sink.n, 180u);
  EXPECT_EQ(sink.gaps, 0u);
}

// The path every real microphone takes (44.1 / 48 kHz through the stream resampler), and the C API
// (push on the "audio thread", pop running the analysis): no allocation in either.
TEST(Live, ResamplingPathAndCApiAllocateNothing) {
  if (!SF_COUNT_ALLOCATIONS) GTEST_SKIP() << "sanitizer build: malloc is not replaced, allocations not counted";
  const auto model = models::load_model(kModel);
  for (double rate : {44100.0, 48000.0}) {
    CountingSink sink;
    engine::SessionConfig sc;
    sc.stream.rt_probe = &probe;
    run_session(model, sc, test_speech(3.0, rate), rate, false, sink, [] {
      g_rt_allocs = 0;
      g_rt_sections = 0;
    });
    EXPECT_GT(g_rt_sections.load(), 500u) << rate;
    EXPECT_EQ(g_rt_allocs.load(), 0u) << rate << " Hz: allocations in the callback / analysis (resampler path)";
    EXPECT_NEAR(static_cast<double>(sink.n), 180.0, 1.0) << rate;
  }
  speechface_model* m = speechface_model_builtin();
  ASSERT_NE(m, nullptr) << speechface_last_error();
  speechface_stream* s = speechface_stream_create(m, 48000, nullptr);
  ASSERT_NE(s, nullptr) << speechface_last_error();
  const auto x = test_speech(2.0, 48000);
  speechface_frame f;
  f.struct_size = sizeof f;
  uint64_t n_frames = 0;
  g_rt_allocs = 0;
  g_rt_sections = 0;
  for (size_t i = 0; i < x.size(); i += 480) {
    probe(true);  // the whole push call, as an audio callback would make it
    speechface_stream_push(s, x.data() + i, std::min<size_t>(480, x.size() - i));
    probe(false);
    for (int r = 1; r == 1;) {  // and each whole pop: the analysis and the frame's copy
      probe(true);
      r = speechface_stream_pop(s, &f);
      probe(false);
      n_frames += r == 1;
    }
  }
  EXPECT_EQ(g_rt_allocs.load(), 0u) << "speechface_stream_push or the analysis inside speechface_stream_pop allocated";
  EXPECT_GT(n_frames, 110u);
  speechface_stream_destroy(s);
  speechface_model_free(m);
}

namespace {
// The model with the first half of its codebook: other sizes, another k-d layout.
models::Model half_model(const models::Model& full) {
  models::Model half = full;
  auto& cb = half.codebook;
  const int64_t n = cb.n_codewords() / 2;
  cb.lsf_rad.resize(static_cast<size_t>(n * cb.lsf_order));
  cb.pcs.resize(static_cast<size_t>(n * cb.n_pcs));
  cb.segment_of.resize(static_cast<size_t>(n));
  if (cb.has_energy()) cb.energy.resize(static_cast<size_t>(n));
  cb.build_search_layout();
  return half;
}
}  // namespace

// The weighter settings the shared-scratch tests run: the default K = 20, K = 256 (the bounded
// search) and K = 256 with every distance (bounded_search off).
struct SearchCase {
  int k;
  bool bounded;  // WeighterConfig::bounded_search
  const char* what;
};
constexpr SearchCase kSearchCases[] = {{20, true, "K 20"}, {256, true, "K 256, the bounded search"},
                                       {256, false, "K 256, every distance"}};
namespace {
// Streams of several models run in turn on this thread, as serve's loops run their connections: one
// weigher scratch shared by all (fitted to the largest codebook), each stream's audio pushed in
// messages of a size of its own (20 ms, 37 ms, 100 ms ...), the frames taken after each push.
// before_run: called once everything is allocated.
template <typename Sink>
void run_shared(const std::vector<const models::Model*>& models_of, const engine::StreamConfig& cfg, const std::vector<float>& speech,
                std::vector<Sink>& sinks, std::vector<std::unique_ptr<engine::Stream>>& streams, const std::function<void()>& before_run = {}) {
  models::WeighterScratch scratch;
  for (const auto* m : models_of) scratch.fit(m->codebook, cfg.weighter);
  for (size_t s = 0; s < models_of.size(); ++s) {
    streams.push_back(std::make_unique<engine::Stream>(*models_of[s], cfg, 16000));
    EXPECT_TRUE(streams.back()->share_scratch(&scratch));
    sinks[s].begin(streams.back()->layout());
  }
  if (before_run) before_run();
  const size_t sizes[] = {320, 592, 1600, 256, 4000};
  std::vector<size_t> pos(streams.size(), 0);
  for (bool more = true; more;) {
    more = false;
    for (size_t s = 0; s < streams.size(); ++s) {
      if (pos[s] < speech.size()) {
        const size_t n = std::min(sizes[(s + pos[s] / 256) % 5], speech.size() - pos[s]);
        const engine::RtSection rt(cfg.rt_probe);  // the push, as a callback makes it
        EXPECT_TRUE(streams[s]->push(speech.data() + pos[s], n, engine::steady_now_s()));
        pos[s] += n;
        if (pos[s] == speech.size()) streams[s]->end_input();
        more = true;
      }
      while (const engine::FaceFrame* f = streams[s]->next()) sinks[s].write(*f);
    }
  }
}
}  // namespace

// Streams of two models one thread runs in turn on a shared weigher scratch: nothing allocates in
// the real-time sections (push, the per-frame analysis), at K = 20, 256 bounded and 256 in full.
TEST(Live, StreamsSharingAScratchAllocateNothing) {
  if (!SF_COUNT_ALLOCATIONS) GTEST_SKIP() << "sanitizer build: malloc is not replaced, allocations not counted";
  const auto full = models::load_model(kModel);
  const models::Model half = half_model(full);
  for (const SearchCase c : kSearchCases) {
    SCOPED_TRACE(c.what);
    engine::StreamConfig cfg;
    cfg.weighter.max_candidates = c.k;
    cfg.weighter.bounded_search = c.bounded;
    cfg.rt_probe = &probe;
    constexpr int kStreams = 4;
    std::vector<CountingSink> sinks(kStreams);
    std::vector<std::unique_ptr<engine::Stream>> streams;
    run_shared({&full, &half, &full, &half}, cfg, test_speech(2.0), sinks, streams, [] {
      g_rt_allocs = 0;
      g_rt_sections = 0;
    });
    EXPECT_GT(g_rt_sections.load(), kStreams * 120u);
    EXPECT_EQ(g_rt_allocs.load(), 0u) << "allocations in a stream's push or analysis";
    for (int s = 0; s < kStreams; ++s) {
      EXPECT_EQ(sinks[s].n, 120u) << "stream " << s;
      EXPECT_EQ(sinks[s].gaps, 0u) << "stream " << s;
    }
  }
}

TEST(Live, SelfCheckTheAllocationCounterCanFail) {
  if (!SF_COUNT_ALLOCATIONS) GTEST_SKIP() << "sanitizer build: malloc is not replaced";
  g_rt_allocs = 0;
  probe(true);
  auto* p = new std::vector<int>(100);
  probe(false);
  delete p;
  EXPECT_GT(g_rt_allocs.load(), 0u);
}


TEST(Live, StalledSinkNeverStallsAnalysis) {
  const auto model = models::load_model(kModel);
  engine::SessionConfig sc;
  CountingSink sink(0.2);  // 5 frames/s against 60 produced: the sink falls behind at once
  const auto t0 = std::chrono::steady_clock::now();
  const auto st = run_session(model, sc, test_speech(3.0), 16000, true, sink).stats;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(st.audio_blocks_dropped, 0u) << "analysis stalled behind the sink";
  EXPECT_EQ(st.frames_analysed, 180u);
  EXPECT_GT(st.frames_dropped, 100u);
  EXPECT_EQ(st.frames_emitted + st.frames_dropped, 180u) << "frames lost without being counted";
  EXPECT_LT(wall, 3.0 + sc.sink_drain_timeout_s + 1.0) << "shutdown waited too long for a stalled sink";
}

TEST(Live, IdleThreadsSleepUntilTheNextCallbackIsDue) {
  // A paced source (256-sample callbacks, 62.5 per second): the analysis thread sleeps until the
  // callback completing the next frame is due and the sink waits for frames. Polling every 0.5 ms
  // would wake each thread about 2000 times per second.
  const auto model = models::load_model(kModel);
  CountingSink sink;
  const double seconds = 2.0;
  const auto st = run_session(model, {}, test_speech(seconds), 16000, true, sink).stats;
  EXPECT_EQ(sink.n, 120u);
  EXPECT_EQ(sink.gaps, 0u);
  EXPECT_EQ(st.audio_blocks_dropped + st.frames_dropped, 0u);
  EXPECT_LT(st.analysis_wakeups, static_cast<uint64_t>(700 * seconds)) << "analysis thread polls";
  EXPECT_LT(st.sink_wakeups, static_cast<uint64_t>(150 * seconds)) << "sink thread polls";
  EXPECT_GT(st.analysis_wakeups + st.sink_wakeups, 0u);
}

namespace {
class RecordingSink final : public engine::FrameSink {
 public:
  void begin(const engine::FrameLayout&) override {}
  bool write(const engine::FaceFrame& f) override {
    rows.push_back(io::csv_row(f.pose_time_s, f.pcs, f.n_pcs, f.points, f.n_dims));
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "recording"; }
  std::vector<std::string> rows;
};
// The frames of one stream in a session of its own (the reference the pools are held to); returns their count.
size_t run_alone(const models::Model& model, const engine::StreamConfig& cfg, const std::vector<float>& speech,
                 RecordingSink* sink) {
  engine::SessionConfig sc;
  sc.stream = cfg;
  sc.lossless = true;
  run_session(model, sc, speech, 16000, false, *sink);
  return sink->rows.size();
}
}  // namespace

// Streams of two models (the built-in one and a model of half its codebook: other sizes, another
// k-d layout) run in turn on one thread's shared scratch, pushed in uneven messages, give exactly
// the frames each gives alone in a session of its own (queued, 256-sample blocks), bit for bit:
// each stream's weighter reads only its own model, whatever the scratch held before.
TEST(Live, StreamsSharingAScratchEqualSingleStreams) {
  const auto full = models::load_model(kModel);
  const models::Model half = half_model(full);
  const models::Model* models_[2] = {&full, &half};
  const auto speech = test_speech(2.0);
  for (const SearchCase c : kSearchCases) {
    SCOPED_TRACE(c.what);
    engine::StreamConfig cfg;
    cfg.weighter.max_candidates = c.k;
    cfg.weighter.bounded_search = c.bounded;
    RecordingSink alone[2];
    for (int m = 0; m < 2; ++m) ASSERT_EQ(run_alone(*models_[m], cfg, speech, &alone[m]), 120u);
    ASSERT_NE(alone[0].rows, alone[1].rows) << "the two models should give different frames";
    constexpr int kStreams = 6;
    std::vector<RecordingSink> sinks(kStreams);
    std::vector<std::unique_ptr<engine::Stream>> streams;
    std::vector<const models::Model*> of;
    for (int s = 0; s < kStreams; ++s) of.push_back(models_[s % 2]);
    run_shared(of, cfg, speech, sinks, streams);
    for (int s = 0; s < kStreams; ++s) {
      EXPECT_TRUE(streams[s]->done());
      EXPECT_EQ(sinks[s].rows, alone[s % 2].rows) << "stream " << s << " (model " << s % 2 << ")";
    }
  }
}

// The C API across two threads, as an application runs it: the "audio thread" pushes 20 ms blocks at
// 48 kHz as fast as it can (the queue holds them all), the popper pops on its own thread until the
// end; TSan (scripts/test.sh stage 3) checks the hand-off. Every frame arrives, in order, and equals
// the frames of the same audio pushed and popped on one thread.
TEST(Live, CApiPushAndPopOnTwoThreads) {
  speechface_model* m = speechface_model_builtin();
  ASSERT_NE(m, nullptr) << speechface_last_error();
  const auto x = test_speech(3.0, 48000);
  speechface_options o;
  o.struct_size = sizeof o;
  speechface_options_default(&o);
  o.queue_blocks = 4096;
  auto collect = [&](bool two_threads) {
    speechface_stream* s = speechface_stream_create(m, 48000, &o);
    EXPECT_NE(s, nullptr) << speechface_last_error();
    std::vector<speechface_frame> frames;
    std::atomic<bool> pushed{false};
    auto pusher = [&] {
      for (size_t i = 0; i < x.size(); i += 960) EXPECT_EQ(speechface_stream_push(s, x.data() + i, std::min<size_t>(960, x.size() - i)), 0);
      EXPECT_EQ(speechface_stream_finish(s), 0);  // the pusher's own, after its last push
      pushed = true;
    };
    auto popper = [&] {
      speechface_frame f;
      f.struct_size = sizeof f;
      for (;;) {
        const bool end = pushed.load();  // read before the pop: a 0 after the end was seen means none left
        const int r = speechface_stream_pop(s, &f);
        EXPECT_GE(r, 0) << speechface_last_error();
        if (r == 1) frames.push_back(f);
        else if (end) break;
        else std::this_thread::yield();
      }
    };
    if (two_threads) {
      std::thread a(pusher), b(popper);
      a.join();
      b.join();
    } else {
      pusher();
      popper();
    }
    speechface_stats st;
    st.struct_size = sizeof st;
    EXPECT_EQ(speechface_stream_stats(s, &st), 0);
    EXPECT_EQ(st.audio_blocks_dropped, 0u);
    EXPECT_EQ(st.frames_out, frames.size());
    speechface_stream_destroy(s);
    return frames;
  };
  const auto one = collect(false), two = collect(true);
  ASSERT_EQ(one.size(), 180u);
  ASSERT_EQ(two.size(), one.size());
  for (size_t t = 0; t < one.size(); ++t) {
    ASSERT_EQ(two[t].index, static_cast<int64_t>(t));
    for (int d = 0; d < one[t].n_coords; ++d) ASSERT_EQ(two[t].points[d], one[t].points[d]) << "frame " << t;
  }
  speechface_model_free(m);
}

namespace {
double rss_mb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

// total_samples of a loop over x at 16 kHz, as fast as the queue takes them, RSS sampled every 5 %.
class LoopSource final : public engine::Source {
 public:
  LoopSource(const std::vector<float>& x, int64_t total_samples, engine::BlockQueue& q) : x_(x), total_(total_samples), q_(q) {}
  ~LoopSource() override { stop(); }
  void start() override {
    thread_ = std::thread([this] {
      int64_t pos = 0;
      while (pos < total_ && !stop_) {
        const uint32_t n = static_cast<uint32_t>(std::min<int64_t>(256, total_ - pos));
        while (!stop_ && q_.size_approx() + 2 >= q_.capacity()) std::this_thread::sleep_for(std::chrono::microseconds(200));
        q_.push(x_.data() + (pos % static_cast<int64_t>(x_.size() - 256)), n, 1, engine::steady_now_s());
        pos += n;
        if (pos % (total_ / 20 / 256 * 256 + 256) < 256) rss.push_back(rss_mb());
      }
      done_ = true;
    });
  }
  void stop() noexcept override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  double rate_hz() const override { return 16000; }
  double buffer_latency_s() const override { return 0; }
  bool finished() const override { return done_; }
  std::string error() const override { return ""; }
  std::string description() const override { return "loop"; }
  std::vector<double> rss;  // read after stop()

 private:
  const std::vector<float>& x_;
  int64_t total_;
  engine::BlockQueue& q_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, done_{false};
};
}  // namespace

// Soak: an hour of audio (SPEECHFACE_SOAK_S overrides) through a session as fast as it runs, a
// consumer that keeps up: no drops, the exact frame count, and resident memory flat after warm-up.
TEST(Live, SoakOneHourFlatMemoryExactCount) {
  const char* env = std::getenv("SPEECHFACE_SOAK_S");
  const double soak_s = env ? std::atof(env) : 3600.0;
  const auto model = models::load_model(kModel);
  const auto speech = test_speech(20.0);
  engine::SessionConfig sc;
  sc.device = false;
  sc.lossless = true;
  CountingSink sink;
  const int64_t total = static_cast<int64_t>(soak_s * 16000);
  LoopSource* source = nullptr;
  engine::LiveSession session(model, sc, [&](engine::BlockQueue& q) {
    auto s = std::make_unique<LoopSource>(speech, total, q);
    source = s.get();
    return s;
  }, sink);
  const auto t0 = std::chrono::steady_clock::now();
  const auto st = session.run(nullptr).stats;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::vector<double>& rss = source->rss;
  dsp::AnalysisConfig ac = model.analysis;
  EXPECT_EQ(st.frames_emitted, static_cast<uint64_t>(ac.n_frames(total))) << "frame count";
  EXPECT_EQ(sink.n, st.frames_emitted);
  EXPECT_EQ(sink.gaps, 0u);
  EXPECT_EQ(st.frames_dropped, 0u);
  EXPECT_EQ(st.audio_blocks_dropped, 0u);
  ASSERT_GE(rss.size(), 10u);
  const double warm = rss[2], peak = *std::max_element(rss.begin() + 2, rss.end());
  // Sanitizer runtimes grow their own memory (TSan history, ASan quarantine): RSS is asserted in
  // the plain build only (stage 1 of scripts/test.sh, the full hour).
  if (SF_COUNT_ALLOCATIONS) EXPECT_LT(peak - warm, 2.0) << "RSS grew from " << warm << " MB to " << peak << " MB";
  std::printf("soak: %.0f s of audio in %.1f s (%.0fx real time), %llu frames, RSS %.1f MB after warm-up, peak %.1f MB\n",
              soak_s, wall, soak_s / wall, static_cast<unsigned long long>(st.frames_emitted), warm, peak);
}
