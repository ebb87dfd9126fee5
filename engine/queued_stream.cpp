#include "queued_stream.h"

#include <algorithm>
#include <cmath>

namespace speechface::engine {
namespace {
constexpr double kArrivalMarginPeriods = 0.25;  // wake this much of a callback period early (jitter),
constexpr double kMaxArrivalMarginS = 0.001;    // at most 1 ms
}  // namespace

QueuedStream::QueuedStream(const models::Model& model, const StreamConfig& stream, double input_rate_hz,
                           const QueuedStreamConfig& config, BlockQueue* input)
    : own_input_(input ? nullptr : std::make_unique<BlockQueue>(config.queue_blocks, stream.rt_probe)),
      input_(input ? input : own_input_.get()),
      stream_(model, stream, input_rate_hz),
      config_(config),
      analysis_rate_hz_(model.analysis.sample_rate_hz) {
  if (config.record_max_s > 0) record_.reserve(static_cast<size_t>(config.record_max_s * model.analysis.sample_rate_hz));
}

bool QueuedStream::push(const float* samples, size_t n, double capture_time_s) noexcept {
  bool ok = true;
  while (n > 0) {  // BlockQueue::push takes 32-bit counts
    const uint32_t k = static_cast<uint32_t>(std::min<size_t>(n, 1u << 20));
    ok &= input_->push(samples, k, 1, capture_time_s);
    samples += k;
    n -= k;
  }
  return ok;
}

bool QueuedStream::feed() {
  if (!input_->pop(block_)) return false;
  if (block_.clock_frame != last_clock_frame_) {  // the first block of a new callback
    if (last_clock_frame_ >= 0) {
      const int64_t callback_frames = block_.clock_frame - last_clock_frame_;
      callback_16k_ = static_cast<double>(callback_frames) * analysis_rate_hz_ / stream_.input_rate_hz();
      callback_period_s_ = static_cast<double>(callback_frames) / stream_.input_rate_hz();
      paced_ = block_.capture_time_s - last_arrival_s_ >= 0.9 * callback_period_s_;
      arrival_margin_s_ = std::min(kArrivalMarginPeriods * callback_period_s_, kMaxArrivalMarginS);
    }
    last_clock_frame_ = block_.clock_frame;
    last_arrival_s_ = block_.capture_time_s;
  }
  stream_.push(block_.samples, block_.n, block_.capture_time_s, block_.clock_frame);
  return true;
}

void QueuedStream::record_input() {
  const int64_t have = static_cast<int64_t>(record_.size()), total = stream_.stats().samples_in;
  const size_t room = record_.capacity() - record_.size();
  if (total <= have || room == 0) return;
  const size_t n = static_cast<size_t>(std::min<int64_t>(total - have, static_cast<int64_t>(room)));
  const size_t at = record_.size();
  record_.resize(at + n);  // within the capacity reserved: no allocation
  record_.resize(at + stream_.copy_input_16k(have, record_.data() + at, n));
}

void QueuedStream::publish(const FaceFrame& f) {
  constexpr auto r = std::memory_order_relaxed;
  const StreamStats st = stream_.stats();
  frames_out_.store(st.frames_out, r);
  frames_analysed_.store(st.frames_analysed, r);
  samples_in_.store(st.samples_in, r);
  compute_max_ms_.store(st.compute_max_ms, r);
  compute_mean_ms_.store(st.compute_mean_ms, r);
  if (f.capture_time_s > 0) {
    newest_hist_.record(1000.0 * (f.emit_time_s - f.capture_time_s));
    service_hist_.record(1000.0 * (f.emit_time_s - f.ready_time_s));
    latency_hist_.record(1000.0 * (f.emit_time_s - f.pose_capture_time_s));
  }
}

const FaceFrame* QueuedStream::next() {
  for (;;) {
    if (const FaceFrame* f = stream_.next()) {
      publish(*f);
      return f;
    }
    if (record_.capacity()) record_input();  // the block just read, before the next is lent (or the end's tail)
    if (ended_) return nullptr;
    if (stop_requested_.load(std::memory_order_acquire)) {  // stop now: what is queued is not analysed
      while (input_->pop(block_)) blocks_discarded_.fetch_add(1, std::memory_order_relaxed);
    } else if (feed()) {
      continue;
    } else if (!input_done_.load(std::memory_order_acquire)) {
      return nullptr;  // the look-ahead is not here yet
    } else if (feed()) {
      continue;  // pushed just before the end was set
    }
    stream_.end_input();
    ended_ = true;
  }
}

double QueuedStream::input_expected_s() const {
  if (stream_.done()) return std::numeric_limits<double>::infinity();
  const int64_t need = stream_.samples_to_next_frame();
  if (!paced_ || ended_ || need <= 0 || callback_16k_ <= 0 || !input_->empty() || input_done_.load(std::memory_order_relaxed))
    return 0.0;
  // Callbacks bring callback_16k_ samples every callback period, the first due one period after the last.
  return last_arrival_s_ + std::ceil(static_cast<double>(need) / callback_16k_) * callback_period_s_ - arrival_margin_s_;
}

QueuedStreamStats QueuedStream::stats() const {
  constexpr auto r = std::memory_order_relaxed;
  QueuedStreamStats s;
  s.frames_out = frames_out_.load(r);
  s.audio_blocks_dropped = input_->n_dropped_blocks.load(r);
  s.xruns = input_->n_xruns.load(r);
  s.audio_blocks_discarded = blocks_discarded_.load(r);
  s.samples_in = samples_in_.load(r);
  s.frames_analysed = frames_analysed_.load(r);
  s.compute_max_ms = compute_max_ms_.load(r);
  s.compute_mean_ms = compute_mean_ms_.load(r);
  s.latency = latency_hist_.stats();
  s.newest_latency = newest_hist_.stats();
  s.service_latency = service_hist_.stats();
  return s;
}

}  // namespace speechface::engine
