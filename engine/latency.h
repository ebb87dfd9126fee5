// speechface engine: latency, as a stream's owners measure and predict it.
//   - LatencyHistogram: one type for every latency the engine reports (a stream's percentiles, a
//     server's Prometheus histogram over all its streams): fixed bins, lock-free, any number of
//     writers, read while written.
//   - LatencyBudget: the latency a stream adds by construction, computed in one place
//     (Stream::latency_budget).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace speechface::engine {

struct LatencyStats {
  uint64_t n = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
};

// 0.1 ms bins up to 100 ms, then 2 ms bins up to 2 s, then one bin beyond: every Prometheus bucket
// bound serve exports (10 ms .. 1 s) is a bin edge, so its cumulative counts are exact.
class LatencyHistogram {
 public:
  LatencyHistogram();
  // One writer (a stream's consumer): plain relaxed loads and stores, no locked instruction; readers
  // on other threads see each counter whole.
  void record(double ms) noexcept;
  // Several writers at once (a server's histogram over all its streams): atomic read-modify-writes.
  void record_shared(double ms) noexcept;
  LatencyStats stats() const;       // percentiles at bin centres; max exact
  uint64_t count() const { return n_.load(std::memory_order_relaxed); }
  uint64_t count_at_most(double ms) const;  // Prometheus' cumulative bucket (ms a bin edge)
  double sum_ms() const { return sum_ms_.load(std::memory_order_relaxed); }
  // The percentiles of several histograms pooled (e.g. every stream of a benchmark).
  static LatencyStats merged(const std::vector<const LatencyHistogram*>& hists);

 private:
  std::unique_ptr<std::atomic<uint64_t>[]> bins_;
  std::atomic<uint64_t> n_{0};
  std::atomic<double> max_ms_{0}, sum_ms_{0};
};

// Audio -> frame, by construction: the device's buffer (the caller's), the stream resampler's delay,
// half the analysis window (a frame's look-ahead), the smoother's delay, and the compute of a frame.
struct LatencyBudget {
  double device_s = 0, resampler_s = 0, half_window_s = 0, smoother_s = 0, compute_s = 0;
  int smoother_frames = 0;
  double total_s() const { return device_s + resampler_s + half_window_s + smoother_s + compute_s; }
  std::string text() const;  // "64.4 ms = device buffer 16.0 ms + ..."
};

}  // namespace speechface::engine
