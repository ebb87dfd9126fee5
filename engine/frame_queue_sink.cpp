#include "frame_queue_sink.h"

namespace speechface::engine {

FrameQueueSink::FrameQueueSink(size_t capacity, SharedLatencyHistogram* histogram)
    : queue_(capacity, 1, 0), token_(std::make_unique<moodycamel::ProducerToken>(queue_)), hist_(histogram) {}

bool FrameQueueSink::write(const FaceFrame& f) {
  if (!queue_.try_enqueue(*token_, f)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return true;  // a slow consumer is not a failed sink: count and go on
  }
  delivered_.fetch_add(1, std::memory_order_relaxed);
  if (hist_ && f.pose_capture_time_s > 0) hist_->record_shared(1000.0 * (f.emit_time_s - f.pose_capture_time_s));
  return true;
}

}  // namespace speechface::engine
