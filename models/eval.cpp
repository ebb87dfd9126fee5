#include "eval.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace speechface::models {

std::vector<uint8_t> speech_mask(const std::vector<double>& energy_db, const SpeechMaskConfig& config) {
  const int64_t n = static_cast<int64_t>(energy_db.size());
  std::vector<uint8_t> mask(static_cast<size_t>(n), 0);
  if (n == 0) return mask;
  // Median filter, odd length nearest to 112 ms (7 frames at 60 Hz), shrinking at the edges.
  int len = static_cast<int>(std::lround(config.median_ms * config.frame_rate_hz / 1000.0));
  if (len % 2 == 0) ++len;
  const int half = len / 2;
  std::vector<double> filtered(static_cast<size_t>(n)), win;
  for (int64_t t = 0; t < n; ++t) {
    win.assign(energy_db.begin() + std::max<int64_t>(0, t - half), energy_db.begin() + std::min<int64_t>(n, t + half + 1));
    std::nth_element(win.begin(), win.begin() + win.size() / 2, win.end());
    filtered[t] = win[win.size() / 2];
  }
  std::vector<double> sorted = filtered;
  std::sort(sorted.begin(), sorted.end());
  const double peak = sorted[static_cast<size_t>(std::floor(0.95 * (n - 1)))];
  const double threshold = peak - config.below_peak_db;
  for (int64_t t = 0; t < n; ++t) mask[t] = filtered[t] > threshold ? 1 : 0;
  return mask;
}

double pearson(const double* x, const double* y, int64_t n, int64_t sx, int64_t sy, const std::vector<uint8_t>& mask) {
  double mx = 0, my = 0;
  int64_t m = 0;
  for (int64_t t = 0; t < n; ++t)
    if (mask[t]) {
      mx += x[t * sx];
      my += y[t * sy];
      ++m;
    }
  if (m < 3) return std::numeric_limits<double>::quiet_NaN();
  mx /= m;
  my /= m;
  double sxy = 0, sxx = 0, syy = 0;
  for (int64_t t = 0; t < n; ++t)
    if (mask[t]) {
      const double a = x[t * sx] - mx, b = y[t * sy] - my;
      sxy += a * b;
      sxx += a * a;
      syy += b * b;
    }
  if (sxx <= 0 || syy <= 0) return std::numeric_limits<double>::quiet_NaN();
  return sxy / std::sqrt(sxx * syy);
}

}  // namespace speechface::models
