#include "latency.h"

#include <cmath>
#include <cstdio>

namespace speechface::engine {
namespace latency_bins {

double top_ms(size_t i) { return i < kFineBins ? (i + 1) * kFineBinMs : kFineMs + static_cast<double>(i + 1 - kFineBins) * kCoarseBinMs; }

LatencyStats summarise(const std::vector<uint64_t>& hist, double max_ms) {
  auto centre = [](size_t i) {
    return i < kFineBins ? (i + 0.5) * kFineBinMs : kFineMs + (static_cast<double>(i - kFineBins) + 0.5) * kCoarseBinMs;
  };
  LatencyStats l;
  for (uint64_t c : hist) l.n += c;
  if (!l.n) return l;
  auto pct = [&](double q) {
    const uint64_t target = static_cast<uint64_t>(std::ceil(q * static_cast<double>(l.n)));
    uint64_t acc = 0;
    for (size_t i = 0; i < hist.size(); ++i) {
      acc += hist[i];
      if (acc >= target) return i < kLast ? centre(i) : max_ms;
    }
    return max_ms;
  };
  l.p50_ms = pct(0.5);
  l.p99_ms = pct(0.99);
  l.max_ms = max_ms;
  return l;
}

}  // namespace latency_bins

namespace {
std::string ms(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f ms", 1000.0 * s);
  return b;
}
}  // namespace

std::string LatencyBudget::text() const {
  std::string s = ms(total_s()) + " = device buffer " + ms(device_s);
  if (resampler_s > 0) s += " + resampler " + ms(resampler_s);
  s += " + half window " + ms(half_window_s) + " + smoother delay " + ms(smoother_s) + " (" +
       std::to_string(smoother_frames) + " frames, compensated in pose time) + compute " + ms(compute_s);
  return s;
}

}  // namespace speechface::engine
