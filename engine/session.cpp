#include "session.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

namespace speechface::engine {
namespace {
constexpr double kIdleSleepS = 0.0005;
constexpr double kMaxIdleSleepS = 0.02;  // bounds how late end of input is noticed
constexpr size_t kFrameQueueFrames = 512;  // analysis -> sink: ~8.5 s of 60 Hz frames

// Sleeps until wake_s (steady time), at most kMaxIdleSleepS; a 0.5 ms poll when wake_s has passed.
void idle_until(double wake_s) {
  const double wait_s = wake_s - steady_now_s();
  sleep_s(wait_s > kIdleSleepS ? std::min(wait_s, kMaxIdleSleepS) : kIdleSleepS);
}
}  // namespace

LiveSession::LiveSession(const models::Model& model, const SessionConfig& config, const SourceFactory& make_source,
                         FrameSink& sink)
    : config_(config), sink_(sink), rate_hz_(model.analysis.sample_rate_hz), frames_(kFrameQueueFrames, 1, 0) {
  frame_token_ = std::make_unique<moodycamel::ProducerToken>(frames_);
  // The device is opened before its rate is known, so the queue it pushes into is the session's.
  input_ = std::make_unique<BlockQueue>(config_.queue.queue_blocks, config_.stream.rt_probe);
  source_ = make_source(*input_);
  stream_ = std::make_unique<QueuedStream>(model, config_.stream, source_->rate_hz(), config_.queue, input_.get());
  budget_ = stream_->stream().latency_budget(source_->buffer_latency_s());
}

LiveSession::~LiveSession() {
  if (source_) source_->stop();
  if (stream_) stream_->stop();
  join();
}

void LiveSession::join() {
  if (analysis_thread_.joinable()) analysis_thread_.join();
  if (sink_thread_.joinable()) sink_thread_.join();
}

std::string LiveSession::describe() const {
  char rate[32];
  std::snprintf(rate, sizeof rate, "%g", source_->rate_hz());
  return source_->description() + " at " + rate + " Hz -> " + sink_.description();
}

void LiveSession::analysis_loop() {
  while (!stream_->done()) {
    if (const FaceFrame* f = stream_->next()) {
      if (config_.lossless) {
        while (!frames_.try_enqueue(*frame_token_, *f)) sleep_s(kIdleSleepS);  // the sink makes room
      } else if (!frames_.try_enqueue(*frame_token_, *f)) {
        frames_dropped_.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      frames_ready_.signal();  // a futex wake only if the sink sleeps; never waits
      continue;
    }
    if (stream_->done()) break;
    idle_until(stream_->input_expected_s());
    analysis_wakeups_.fetch_add(1, std::memory_order_relaxed);
  }
  analysis_done_ = true;
  frames_ready_.signal();
}

void LiveSession::deliver(FaceFrame& f) {
  if (drain_started_s_ < 0 && analysis_done_.load()) drain_started_s_ = steady_now_s();
  const bool late = !config_.lossless && drain_started_s_ >= 0 && steady_now_s() - drain_started_s_ > config_.sink_drain_timeout_s;
  if (sink_write_failed_ || late) {
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  f.emit_time_s = steady_now_s();
  if (!sink_.write(f)) {
    sink_write_failed_ = true;
    sink_error_ = sink_.error();
    sink_failed_ = true;
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  frames_emitted_.fetch_add(1, std::memory_order_relaxed);
  if (f.capture_time_s > 0) {
    newest_hist_.record(1000.0 * (f.emit_time_s - f.capture_time_s));
    service_hist_.record(1000.0 * (f.emit_time_s - f.ready_time_s));
    latency_hist_.record(1000.0 * (f.emit_time_s - f.pose_capture_time_s));
  }
}

bool LiveSession::sink_step() {
  if (drain_started_s_ < 0 && analysis_done_.load()) drain_started_s_ = steady_now_s();
  bool got = false;
  while (frames_.try_dequeue(sink_frame_)) {
    got = true;
    deliver(sink_frame_);
  }
  if (!got && drain_started_s_ >= 0) {
    // Analysis finished before this check: one last look catches a frame enqueued in between.
    if (frames_.try_dequeue(sink_frame_)) {
      deliver(sink_frame_);
      return true;
    }
    if (!sink_write_failed_ && !sink_.finish()) sink_error_ = sink_.error();
    if (sink_error_.empty()) sink_error_ = sink_.error();
    sink_done_ = true;
    return true;
  }
  return got;
}

// Idle: wait for the analysis thread's signal (a frame queued, or analysis finished); the timeout
// only bounds the drain deadline check.
void LiveSession::sink_loop() {
  while (!sink_done_.load(std::memory_order_relaxed)) {
    if (sink_step()) continue;
    if (frames_ready_.wait(static_cast<std::int64_t>(kMaxIdleSleepS * 1e6)))
      while (frames_ready_.tryWait()) {
      }
    sink_wakeups_.fetch_add(1, std::memory_order_relaxed);
  }
}

SessionOutcome LiveSession::run(const std::atomic<int>* stop_flag) {
  SessionOutcome out;
  sink_.begin(stream_->stream().layout());
  analysis_thread_ = std::thread([this] { analysis_loop(); });
  sink_thread_ = std::thread([this] { sink_loop(); });
  source_->start();
  const auto t0 = std::chrono::steady_clock::now();
  uint64_t last_callbacks = 0;
  auto last_progress = t0;
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const auto now = std::chrono::steady_clock::now();
    if (stop_flag && stop_flag->load()) {
      out.stopped = true;
      break;
    }
    if (source_->finished()) break;
    if (config_.device && config_.duration_s > 0 && std::chrono::duration<double>(now - t0).count() >= config_.duration_s) break;
    if (sink_failed_.load()) break;
    out.error = source_->error();
    if (!out.error.empty()) break;
    if (config_.device) {  // a device that stops delivering: no callbacks for watchdog_s
      const uint64_t cb = input_->n_callbacks.load();
      if (cb != last_callbacks) {
        last_callbacks = cb;
        last_progress = now;
      } else if (std::chrono::duration<double>(now - last_progress).count() > config_.watchdog_s) {
        char b[32];
        std::snprintf(b, sizeof b, "%g", config_.watchdog_s);
        out.error = source_->description() + ": no audio for " + b + " s (device gone or stalled)";
        break;
      }
    }
  }
  if (!out.error.empty()) source_->abandon();  // a dead server can hang stream teardown: leave it
  source_->stop();
  if (out.stopped || !out.error.empty()) stream_->stop();
  else stream_->end_input();
  join();
  out.sink_failed = sink_failed_.load();
  out.stats = stats();
  return out;
}

LiveStats LiveSession::stats() const {
  const QueuedStreamStats st = stream_->stats();
  LiveStats s;
  s.frames_emitted = frames_emitted_.load();
  s.frames_dropped = frames_dropped_.load();
  s.audio_blocks_dropped = st.audio_blocks_dropped;
  s.xruns = st.xruns;
  s.audio_blocks_discarded = st.audio_blocks_discarded;
  s.samples_in = st.samples_in;
  s.frames_analysed = st.frames_analysed;
  s.analysis_wakeups = analysis_wakeups_.load();
  s.sink_wakeups = sink_wakeups_.load();
  s.compute_max_ms = st.compute_max_ms;
  s.compute_mean_ms = st.compute_mean_ms;
  s.latency = latency_hist_.stats();
  s.newest_latency = newest_hist_.stats();
  s.service_latency = service_hist_.stats();
  s.sink_error = sink_done_.load() ? sink_error_ : "";
  return s;
}

std::string summary_text(const LiveStats& st, double rate_hz) {
  char b[1024];
  std::snprintf(b, sizeof b,
                "%llu frames emitted (%lld samples, %.2f s of audio), drops: audio queue %llu blocks, "
                "frame queue %llu frames; xruns %llu; capture-to-emit latency (pose audio) p50 %.1f ms, p99 %.1f ms, "
                "max %.1f ms (%llu frames); newest sample to emit p50 %.1f ms, p99 %.1f ms; compute per frame mean "
                "%.3f ms, max %.3f ms; idle wake-ups analysis %llu, sink %llu",
                static_cast<unsigned long long>(st.frames_emitted), static_cast<long long>(st.samples_in),
                st.samples_in / rate_hz, static_cast<unsigned long long>(st.audio_blocks_dropped),
                static_cast<unsigned long long>(st.frames_dropped), static_cast<unsigned long long>(st.xruns),
                st.latency.p50_ms, st.latency.p99_ms, st.latency.max_ms, static_cast<unsigned long long>(st.latency.n),
                st.newest_latency.p50_ms, st.newest_latency.p99_ms, st.compute_mean_ms, st.compute_max_ms,
                static_cast<unsigned long long>(st.analysis_wakeups), static_cast<unsigned long long>(st.sink_wakeups));
  std::string s = b;
  if (st.audio_blocks_discarded)
    s += "; " + std::to_string(st.audio_blocks_discarded) + " queued audio blocks discarded at stop";
  return s;
}

}  // namespace speechface::engine
