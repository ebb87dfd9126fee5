#include "frame_queue_sink.h"

namespace speechface::engine {

void LatencyHistogram::record(double s) noexcept {
  int b = 0;
  while (b < kBuckets && s > kUpperS[b]) ++b;
  count[b].fetch_add(1, std::memory_order_relaxed);
  n.fetch_add(1, std::memory_order_relaxed);
  double cur = sum_s.load(std::memory_order_relaxed);  // several workers may record at once
  while (!sum_s.compare_exchange_weak(cur, cur + s, std::memory_order_relaxed)) {
  }
}

FrameQueueSink::FrameQueueSink(size_t capacity, LatencyHistogram* histogram)
    : queue_(capacity, 1, 0), token_(std::make_unique<moodycamel::ProducerToken>(queue_)), hist_(histogram) {}

bool FrameQueueSink::write(const FaceFrame& f) {
  if (!queue_.try_enqueue(*token_, f)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return true;  // a slow consumer is not a failed sink: count and go on
  }
  delivered_.fetch_add(1, std::memory_order_relaxed);
  if (hist_ && f.pose_capture_time_s > 0) hist_->record(f.emit_time_s - f.pose_capture_time_s);
  return true;
}

}  // namespace speechface::engine
