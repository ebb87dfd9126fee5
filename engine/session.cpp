#include "session.h"

#include <chrono>
#include <cstdio>
#include <thread>

namespace speechface::engine {
namespace {
std::string ms(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f ms", 1000.0 * s);
  return b;
}
}  // namespace

std::string LatencyBudget::text() const {
  std::string s = ms(total_s()) + " = device buffer " + ms(device_s);
  if (resampler_s > 0) s += " + resampler " + ms(resampler_s);
  s += " + half window " + ms(half_window_s) + " + smoother delay " + ms(smoother_s) + " (" +
       std::to_string(smoother_frames) + " frames, compensated in pose time) + compute " + ms(compute_s);
  return s;
}

LiveSession::LiveSession(const models::Model& model, const SessionConfig& config, const SourceFactory& make_source,
                         FrameSink& sink)
    : config_(config), sink_(sink), rate_hz_(model.analysis.sample_rate_hz) {
  LiveConfig lc = config_.live;
  lc.lossless = config_.lossless;
  if (config_.record_s > 0) lc.record_max_s = config_.record_s;
  pipe_ = std::make_unique<LivePipeline>(model, lc);
  source_ = make_source(pipe_->input());
  budget_.compute_s = pipe_->measure_compute_s();
  budget_.device_s = source_->buffer_latency_s();
  budget_.half_window_s = pipe_->half_window_s();
  budget_.smoother_s = pipe_->smoother_delay_s();
  budget_.smoother_frames = pipe_->delay_frames();
  if (source_->rate_hz() != rate_hz_)  // the stream resampler's delay (known once its rates are)
    budget_.resampler_s = StreamResampler(source_->rate_hz(), rate_hz_, kMaxBlockFrames).delay_s();
}

LiveSession::~LiveSession() {
  if (source_) source_->stop();
  if (pipe_) pipe_->finish();
}

std::string LiveSession::describe() const {
  char rate[32];
  std::snprintf(rate, sizeof rate, "%g", source_->rate_hz());
  return source_->description() + " at " + rate + " Hz -> " + sink_.description();
}

SessionOutcome LiveSession::run(const std::atomic<int>* stop_flag) {
  SessionOutcome out;
  pipe_->start(source_->rate_hz(), &sink_);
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
    if (pipe_->sink_failed()) break;
    out.error = source_->error();
    if (!out.error.empty()) break;
    if (config_.device) {  // a device that stops delivering: no callbacks for watchdog_s
      const uint64_t cb = pipe_->input().n_callbacks.load();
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
  if (out.stopped || !out.error.empty()) pipe_->stop();
  else pipe_->finish();
  out.sink_failed = pipe_->sink_failed();
  out.stats = pipe_->stats();
  return out;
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
