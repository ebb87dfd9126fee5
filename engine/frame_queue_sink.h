// speechface engine: a FrameSink that hands frames to another thread (a server's network thread)
// through a bounded lock-free queue. write() runs on the session's sink thread: it copies the frame, never
// blocks, never allocates, and counts what it drops when the consumer (a slow client) falls behind.
#pragma once

#include <atomic>
#include <concurrentqueue/concurrentqueue.h>
#include <memory>
#include <string>

#include "frame.h"
#include "latency.h"

namespace speechface::engine {

class FrameQueueSink final : public FrameSink {
 public:
  // histogram: capture of each frame's pose audio -> write(), shared by many sinks (serve's /metrics).
  FrameQueueSink(size_t capacity_frames, SharedLatencyHistogram* histogram = nullptr);
  void begin(const FrameLayout& layout) override { layout_ = layout; }
  bool write(const FaceFrame& frame) override;  // worker thread
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "frame queue"; }
  // Consumer thread.
  bool pop(FaceFrame& out) { return queue_.try_dequeue(out); }
  const FrameLayout& layout() const { return layout_; }
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  uint64_t delivered() const { return delivered_.load(std::memory_order_relaxed); }

 private:
  moodycamel::ConcurrentQueue<FaceFrame> queue_;
  std::unique_ptr<moodycamel::ProducerToken> token_;
  FrameLayout layout_;
  SharedLatencyHistogram* hist_;
  std::atomic<uint64_t> dropped_{0}, delivered_{0};
};

}  // namespace speechface::engine
