#include "queue.h"

#include <algorithm>

namespace speechface::engine {

BlockQueue::BlockQueue(size_t capacity_blocks, RtProbe probe)
    : capacity_(capacity_blocks), queue_(capacity_blocks, 1, 0), token_(queue_), probe_(probe) {}

bool BlockQueue::push(const float* in, uint32_t n_frames, int n_channels, double capture_time_s) noexcept {
  const RtSection rt(probe_);
  n_callbacks.fetch_add(1, std::memory_order_relaxed);
  bool ok = true;
  const int64_t base = n_frames_in.load(std::memory_order_relaxed);
  uint32_t done = 0;
  while (done < n_frames) {
    const uint32_t n = std::min<uint32_t>(kMaxBlockFrames, n_frames - done);
    scratch_.n = n;
    scratch_.capture_time_s = capture_time_s;
    scratch_.clock_frame = base + n_frames - 1;
    if (!in) {
      for (uint32_t i = 0; i < n; ++i) scratch_.samples[i] = 0.0f;
    } else {
      mix_to_mono(in + static_cast<size_t>(done) * static_cast<size_t>(n_channels), n, n_channels, scratch_.samples);
    }
    if (queue_.try_enqueue(token_, scratch_)) {
      n_pushed_.store(n_pushed_.load(std::memory_order_relaxed) + 1, std::memory_order_release);  // one producer
    } else {
      n_dropped_blocks.fetch_add(1, std::memory_order_relaxed);
      ok = false;
    }
    done += n;
  }
  n_frames_in.store(base + n_frames, std::memory_order_relaxed);
  return ok;
}

}  // namespace speechface::engine
