// speechface engine: a Stream for two threads, the C API's contract and a live session's. One
// thread pushes (an audio callback: real-time safe, into a lock-free BlockQueue), another takes
// frames (next(): pops a block, lends it to the Stream, returns the frames it completes). What the
// queue cannot hold is dropped at push() and counted; stats() may be read from any thread.
//
// A caller that owns one thread (serve's loops, the browser build, a batch job) drives a Stream
// itself and needs none of this.
#pragma once

#include <atomic>
#include <limits>
#include <memory>
#include <vector>

#include "latency.h"
#include "queue.h"
#include "stream.h"

namespace speechface::engine {

struct QueuedStreamConfig {
  size_t queue_blocks = 512;  // push -> next: ~8 s of 256-sample blocks at 16 kHz
  double record_max_s = 0.0;  // > 0: keep up to this much of the 16 kHz audio analysed (recorded())
};

// Counters are atomics: each field is current, the set is not one instant.
struct QueuedStreamStats {
  uint64_t frames_out = 0;              // frames next() returned
  uint64_t audio_blocks_dropped = 0;    // pushed while the queue was full
  uint64_t xruns = 0;                   // device overflow flags (BlockQueue::n_xruns)
  uint64_t audio_blocks_discarded = 0;  // queued but not analysed because stop() was called
  int64_t samples_in = 0;               // 16 kHz samples analysed
  uint64_t frames_analysed = 0;
  double compute_max_ms = 0, compute_mean_ms = 0;  // analysis per frame
  // Push -> next(), per frame: of the pose's own audio (compare: the budget), of the newest sample
  // the frame used, and of the block that completed it (compute and waiting only).
  LatencyStats latency, newest_latency, service_latency;
};

// Threads: push(), input() from one producer; end_input(), stop(), stats() from any thread; the
// rest from one consumer thread. The model must outlive it.
class QueuedStream {
 public:
  // input: a queue the caller owns (a device opened before its rate was known pushes into it; it must
  // outlive this), else one of config.queue_blocks. Throws what Stream's constructor throws.
  QueuedStream(const models::Model& model, const StreamConfig& stream, double input_rate_hz,
               const QueuedStreamConfig& config = {}, BlockQueue* input = nullptr);

  // Producer. Real-time safe: mono samples, any n (split into blocks); false if some were dropped.
  bool push(const float* samples, size_t n, double capture_time_s) noexcept;
  BlockQueue& input() { return *input_; }  // for sources that push interleaved channels themselves
  // After the last push: what is queued is analysed, then the stream's end (zero padding, the flush).
  void end_input() noexcept { input_done_.store(true, std::memory_order_release); }
  // Stop now: audio still queued is discarded (counted); then as end_input().
  void stop() noexcept {
    stop_requested_.store(true, std::memory_order_release);
    end_input();
  }

  // Consumer. The next frame (valid until the next call), or nullptr: none ready yet (or done()).
  const FaceFrame* next();
  bool done() const { return stream_.done(); }
  // Steady time before which no block completing the next frame can arrive from a paced source
  // (0: look now; +inf: done): when an idle consumer should look again.
  double input_expected_s() const;
  const Stream& stream() const { return stream_; }
  // The stream itself, for a caller on one thread that never pushes into the queue (the C API's
  // speechface_stream_process).
  Stream& direct() { return stream_; }
  const std::vector<float>& recorded() const { return record_; }  // after the consumer finished

  QueuedStreamStats stats() const;
  const LatencyHistogram& service_histogram() const { return service_hist_; }

 private:
  bool feed();  // one queued block into the stream; false if none
  void publish(const FaceFrame& f);
  void record_input();

  std::unique_ptr<BlockQueue> own_input_;
  BlockQueue* input_;
  Stream stream_;
  QueuedStreamConfig config_;
  double analysis_rate_hz_;
  AudioBlock block_;                    // the block lent to the stream
  std::atomic<bool> input_done_{false}, stop_requested_{false};
  bool ended_ = false;                  // the stream was told
  // The source's pace, from the blocks' clocks: when the next callback is due.
  int64_t last_clock_frame_ = -1;
  double callback_16k_ = 0, callback_period_s_ = 0, last_arrival_s_ = 0, arrival_margin_s_ = 0;
  bool paced_ = false;
  std::vector<float> record_;
  std::atomic<uint64_t> blocks_discarded_{0}, frames_out_{0}, frames_analysed_{0};
  std::atomic<int64_t> samples_in_{0};
  std::atomic<double> compute_max_ms_{0}, compute_mean_ms_{0};
  LatencyHistogram latency_hist_, newest_hist_, service_hist_;
};

}  // namespace speechface::engine
