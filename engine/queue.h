// speechface engine: the lock-free hand-off from an audio callback to the analysis thread.
//
// Contract: BlockQueue::push() is called from exactly one producer (the audio callback or a file
// source thread), pop() from exactly one consumer (the analysis thread). push() is real-time safe:
// it does not allocate (moodycamel try_enqueue with a producer token made at construction and
// capacity reserved there), does not lock, log or throw. When the queue is full the block is
// dropped and counted.
#pragma once

#include <atomic>
#include <concurrentqueue/concurrentqueue.h>
#include <cstdint>
#include <cstring>

#include "realtime.h"

namespace speechface::engine {

struct AudioBlock {
  double capture_time_s = 0;   // steady-clock time at which frame `clock_frame` arrived
  int64_t clock_frame = 0;     // the newest frame of the callback that delivered this block
  uint32_t n = 0;
  float samples[kMaxBlockFrames];  // mono; only the first n are copied with the block
  AudioBlock() = default;
  // A copy (into and out of the queue) copies the n samples held, not the whole array: a 256-frame
  // callback's block is half the bytes, in queue slots that are cold at hundreds of streams.
  AudioBlock(const AudioBlock& o) noexcept { *this = o; }
  AudioBlock& operator=(const AudioBlock& o) noexcept {
    capture_time_s = o.capture_time_s;
    clock_frame = o.clock_frame;
    n = o.n < kMaxBlockFrames ? o.n : kMaxBlockFrames;
    std::memcpy(samples, o.samples, n * sizeof(float));
    return *this;
  }
};

class BlockQueue {
 public:
  explicit BlockQueue(size_t capacity_blocks, RtProbe probe = nullptr);
  BlockQueue(const BlockQueue&) = delete;
  BlockQueue& operator=(const BlockQueue&) = delete;

  // Real-time safe. Mixes interleaved channels to mono, splits into blocks, enqueues. Returns false
  // if any block was dropped (queue full).
  bool push(const float* interleaved, uint32_t n_frames, int n_channels, double capture_time_s) noexcept;
  // Consumer side (one consumer at a time). An empty queue is told by two counters, without
  // reaching into the queue: a pool looks at hundreds of streams' queues, most of them empty.
  bool empty() const noexcept { return n_popped_ == n_pushed_.load(std::memory_order_acquire); }
  bool pop(AudioBlock& out) noexcept {
    if (empty()) return false;
    if (!queue_.try_dequeue(out)) return false;
    ++n_popped_;
    return true;
  }
  size_t size_approx() const { return queue_.size_approx(); }
  size_t capacity() const { return capacity_; }

  // Producer-written (read from any thread).
  alignas(64) std::atomic<uint64_t> n_dropped_blocks{0};
  std::atomic<uint64_t> n_xruns{0};       // overflow flags reported by the device
  std::atomic<uint64_t> n_callbacks{0};
  std::atomic<int64_t> n_frames_in{0};

 private:
  std::atomic<uint64_t> n_pushed_{0};     // blocks enqueued
  alignas(64) uint64_t n_popped_ = 0;     // consumer-only
  size_t capacity_;
  moodycamel::ConcurrentQueue<AudioBlock> queue_;
  moodycamel::ProducerToken token_;
  AudioBlock scratch_;  // producer-only scratch (sized here, reused)
  RtProbe probe_;
};

}  // namespace speechface::engine
