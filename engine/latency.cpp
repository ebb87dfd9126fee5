#include "latency.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace speechface::engine {
namespace {
constexpr double kFineBinMs = 0.1, kFineMs = 100.0, kCoarseBinMs = 2.0, kMaxBinnedMs = 2000.0;
constexpr size_t kFineBins = 1000;
constexpr size_t kLastBin = kFineBins + 950;  // beyond 2 s
size_t bin_of(double ms) {
  if (!(ms > 0.0)) return 0;
  if (ms < kFineMs) return std::min(kFineBins - 1, static_cast<size_t>(ms / kFineBinMs));
  if (ms >= kMaxBinnedMs) return kLastBin;
  return std::min(kLastBin - 1, kFineBins + static_cast<size_t>((ms - kFineMs) / kCoarseBinMs));
}
double bin_centre_ms(size_t i) {
  return i < kFineBins ? (i + 0.5) * kFineBinMs : kFineMs + (static_cast<double>(i - kFineBins) + 0.5) * kCoarseBinMs;
}
double bin_top_ms(size_t i) { return i < kFineBins ? (i + 1) * kFineBinMs : kFineMs + static_cast<double>(i + 1 - kFineBins) * kCoarseBinMs; }

LatencyStats summarise(const std::vector<uint64_t>& hist, double max_ms) {
  LatencyStats l;
  for (uint64_t c : hist) l.n += c;
  if (!l.n) return l;
  auto pct = [&](double q) {
    const uint64_t target = static_cast<uint64_t>(std::ceil(q * static_cast<double>(l.n)));
    uint64_t acc = 0;
    for (size_t i = 0; i < hist.size(); ++i) {
      acc += hist[i];
      if (acc >= target) return i < kLastBin ? bin_centre_ms(i) : max_ms;
    }
    return max_ms;
  };
  l.p50_ms = pct(0.5);
  l.p99_ms = pct(0.99);
  l.max_ms = max_ms;
  return l;
}

void add_to(std::atomic<double>& a, double v) {
  double cur = a.load(std::memory_order_relaxed);
  while (!a.compare_exchange_weak(cur, cur + v, std::memory_order_relaxed)) {
  }
}

std::string ms(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f ms", 1000.0 * s);
  return b;
}
}  // namespace

LatencyHistogram::LatencyHistogram() : bins_(new std::atomic<uint64_t>[kLastBin + 1]) {
  for (size_t i = 0; i <= kLastBin; ++i) bins_[i].store(0, std::memory_order_relaxed);
}

void LatencyHistogram::record(double ms) noexcept {
  constexpr auto r = std::memory_order_relaxed;
  if (ms > max_ms_.load(r)) max_ms_.store(ms, r);
  auto& bin = bins_[bin_of(ms)];
  bin.store(bin.load(r) + 1, r);
  n_.store(n_.load(r) + 1, r);
  sum_ms_.store(sum_ms_.load(r) + ms, r);
}

void LatencyHistogram::record_shared(double ms) noexcept {
  double cur = max_ms_.load(std::memory_order_relaxed);
  while (ms > cur && !max_ms_.compare_exchange_weak(cur, ms, std::memory_order_relaxed)) {
  }
  bins_[bin_of(ms)].fetch_add(1, std::memory_order_relaxed);
  n_.fetch_add(1, std::memory_order_relaxed);
  add_to(sum_ms_, ms);
}

LatencyStats LatencyHistogram::stats() const { return merged({this}); }

uint64_t LatencyHistogram::count_at_most(double ms) const {
  uint64_t c = 0;
  for (size_t i = 0; i < kLastBin && bin_top_ms(i) <= ms + 1e-9; ++i) c += bins_[i].load(std::memory_order_relaxed);
  return c;
}

LatencyStats LatencyHistogram::merged(const std::vector<const LatencyHistogram*>& hists) {
  std::vector<uint64_t> all(kLastBin + 1, 0);
  double max_ms = 0;
  for (const auto* h : hists) {
    for (size_t i = 0; i <= kLastBin; ++i) all[i] += h->bins_[i].load(std::memory_order_relaxed);
    max_ms = std::max(max_ms, h->max_ms_.load(std::memory_order_relaxed));
  }
  return summarise(all, max_ms);
}

std::string LatencyBudget::text() const {
  std::string s = ms(total_s()) + " = device buffer " + ms(device_s);
  if (resampler_s > 0) s += " + resampler " + ms(resampler_s);
  s += " + half window " + ms(half_window_s) + " + smoother delay " + ms(smoother_s) + " (" +
       std::to_string(smoother_frames) + " frames, compensated in pose time) + compute " + ms(compute_s);
  return s;
}

}  // namespace speechface::engine
