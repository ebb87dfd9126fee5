// speechface engine: latency, as a stream's owners measure and predict it.
//   - LatencyHistogram: one histogram for every latency the engine reports (a stream's percentiles,
//     a server's Prometheus histogram over all its streams): fixed bins, lock-free, read while
//     written. Its counters are 32-bit for a stream (one writer; 2^32 frames are 2 years at 60 Hz,
//     and half the bytes keep hundreds of streams' bins in cache) and 64-bit for a server's
//     (SharedLatencyHistogram: many writers, counted for as long as it runs).
//   - LatencyBudget: the latency a stream adds by construction, computed in one place
//     (Stream::latency_budget).
#pragma once

#include <algorithm>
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

namespace latency_bins {
// 0.1 ms bins up to 100 ms, then 2 ms bins up to 2 s, then one bin beyond: every Prometheus bucket
// bound serve exports (10 ms .. 1 s) is a bin edge, so its cumulative counts are exact.
constexpr double kFineBinMs = 0.1, kFineMs = 100.0, kCoarseBinMs = 2.0, kMaxBinnedMs = 2000.0;
constexpr size_t kFineBins = 1000;
constexpr size_t kLast = kFineBins + 950;  // beyond 2 s
inline size_t of(double ms) {
  if (!(ms > 0.0)) return 0;
  if (ms < kFineMs) return std::min(kFineBins - 1, static_cast<size_t>(ms / kFineBinMs));
  if (ms >= kMaxBinnedMs) return kLast;
  return std::min(kLast - 1, kFineBins + static_cast<size_t>((ms - kFineMs) / kCoarseBinMs));
}
double top_ms(size_t bin);
LatencyStats summarise(const std::vector<uint64_t>& counts, double max_ms);
}  // namespace latency_bins

template <typename Count>
class BasicLatencyHistogram {
 public:
  BasicLatencyHistogram() : bins_(new std::atomic<Count>[latency_bins::kLast + 1]) {
    for (size_t i = 0; i <= latency_bins::kLast; ++i) bins_[i].store(0, std::memory_order_relaxed);
  }
  // One writer (a stream's consumer): relaxed loads and stores, no locked instruction; readers on
  // other threads see each counter whole.
  void record(double ms) noexcept {
    constexpr auto r = std::memory_order_relaxed;
    if (ms > max_ms_.load(r)) max_ms_.store(ms, r);
    auto& bin = bins_[latency_bins::of(ms)];
    bin.store(bin.load(r) + 1, r);
    n_.store(n_.load(r) + 1, r);
    sum_ms_.store(sum_ms_.load(r) + ms, r);
  }
  // Several writers at once (a server's histogram over all its streams): atomic read-modify-writes.
  void record_shared(double ms) noexcept {
    constexpr auto r = std::memory_order_relaxed;
    double cur = max_ms_.load(r);
    while (ms > cur && !max_ms_.compare_exchange_weak(cur, ms, r)) {
    }
    bins_[latency_bins::of(ms)].fetch_add(1, r);
    n_.fetch_add(1, r);
    cur = sum_ms_.load(r);
    while (!sum_ms_.compare_exchange_weak(cur, cur + ms, r)) {
    }
  }
  LatencyStats stats() const { return merged({this}); }  // percentiles at bin centres; max exact
  uint64_t count() const { return n_.load(std::memory_order_relaxed); }
  double sum_ms() const { return sum_ms_.load(std::memory_order_relaxed); }
  uint64_t count_at_most(double ms) const {  // Prometheus' cumulative bucket (ms a bin edge)
    uint64_t c = 0;
    for (size_t i = 0; i < latency_bins::kLast && latency_bins::top_ms(i) <= ms + 1e-9; ++i) c += bins_[i].load(std::memory_order_relaxed);
    return c;
  }
  // The percentiles of several histograms pooled (e.g. every stream of a benchmark).
  static LatencyStats merged(const std::vector<const BasicLatencyHistogram*>& hists) {
    std::vector<uint64_t> all(latency_bins::kLast + 1, 0);
    double max_ms = 0;
    for (const auto* h : hists) {
      for (size_t i = 0; i <= latency_bins::kLast; ++i) all[i] += h->bins_[i].load(std::memory_order_relaxed);
      max_ms = std::max(max_ms, h->max_ms_.load(std::memory_order_relaxed));
    }
    return latency_bins::summarise(all, max_ms);
  }

 private:
  std::unique_ptr<std::atomic<Count>[]> bins_;
  std::atomic<uint64_t> n_{0};
  std::atomic<double> max_ms_{0}, sum_ms_{0};
};
using LatencyHistogram = BasicLatencyHistogram<uint32_t>;        // a stream's (one writer)
using SharedLatencyHistogram = BasicLatencyHistogram<uint64_t>;  // a server's (many writers)

// Audio -> frame, by construction: the device's buffer (the caller's), the stream resampler's delay,
// half the analysis window (a frame's look-ahead), the smoother's delay, and the compute of a frame.
struct LatencyBudget {
  double device_s = 0, resampler_s = 0, half_window_s = 0, smoother_s = 0, compute_s = 0;
  int smoother_frames = 0;
  double total_s() const { return device_s + resampler_s + half_window_s + smoother_s + compute_s; }
  std::string text() const;  // "64.4 ms = device buffer 16.0 ms + ..."
};

}  // namespace speechface::engine
