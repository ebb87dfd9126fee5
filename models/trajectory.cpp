#include "trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace speechface::models {

int64_t FrameTrajectory::n_valid() const {
  return std::count(valid.begin(), valid.end(), uint8_t{1});
}

double trajectory_duration_s(const RawTrajectory& raw) {
  const int64_t n = raw.n_rows();
  if (n == 0) return 0.0;
  if (n == 1) return raw.time_s[0];
  const double period = (raw.time_s[n - 1] - raw.time_s[0]) / static_cast<double>(n - 1);
  return raw.time_s[n - 1] + period;
}

FrameTrajectory resample_trajectory(const RawTrajectory& raw, const std::vector<int>& columns,
                                    int64_t n_frames, const ResampleConfig& config) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const int64_t n_rows = raw.n_rows();
  const int n_src_cols = static_cast<int>(raw.columns.size());
  FrameTrajectory out;
  out.dim = static_cast<int>(columns.size());
  out.n_frames = n_frames;
  out.values.assign(static_cast<size_t>(n_frames * out.dim), nan);
  out.valid.assign(static_cast<size_t>(n_frames), 0);
  if (n_rows < 2 || n_frames == 0) return out;
  const double period = (raw.time_s[n_rows - 1] - raw.time_s[0]) / static_cast<double>(n_rows - 1);
  const bool box = period > 0.0 && 1.0 / period >= 2.0 * config.frame_rate_hz;
  // Box-filter sample points per frame: one per source row, capped (the reader refuses rates above 10 kHz).
  constexpr double kMaxSubSamples = 256.0;
  const int n_sub = box ? static_cast<int>(std::min(kMaxSubSamples, std::ceil(1.0 / (period * config.frame_rate_hz)))) : 1;
  const double sub_step = 1.0 / (config.frame_rate_hz * n_sub);

  std::vector<double> col(static_cast<size_t>(n_rows));
  for (int c = 0; c < out.dim; ++c) {
    const int src = columns[c];
    for (int64_t i = 0; i < n_rows; ++i) col[i] = raw.values[i * n_src_cols + src];
    // Fill short interior gaps by linear interpolation.
    int64_t i = 0;
    while (i < n_rows) {
      if (std::isfinite(col[i])) { ++i; continue; }
      int64_t j = i;
      while (j < n_rows && !std::isfinite(col[j])) ++j;
      if (i > 0 && j < n_rows && raw.time_s[j] - raw.time_s[i - 1] <= config.max_gap_s + period + 1e-9) {
        const double t0 = raw.time_s[i - 1], t1 = raw.time_s[j];
        for (int64_t k = i; k < j; ++k) {
          const double u = (raw.time_s[k] - t0) / (t1 - t0);
          col[k] = col[i - 1] + u * (col[j] - col[i - 1]);
        }
      }
      i = j;
    }
    // Linear interpolation of the (gap-filled) column at time t; NaN outside the samples.
    auto interp = [&](double t) -> double {
      const auto hi = std::lower_bound(raw.time_s.begin(), raw.time_s.end(), t) - raw.time_s.begin();
      if (hi < n_rows && raw.time_s[hi] == t) return col[hi];
      if (hi == 0 || hi >= n_rows) return nan;
      const double t0 = raw.time_s[hi - 1], t1 = raw.time_s[hi];
      return col[hi - 1] + (t - t0) / (t1 - t0) * (col[hi] - col[hi - 1]);
    };
    for (int64_t n = 0; n < n_frames; ++n) {
      const double t = n / config.frame_rate_hz;
      // Box filter one frame wide, sampled at n_sub points placed symmetrically about t (exact for
      // linear motion: no time shift). A NaN anywhere masks the frame.
      double acc = 0.0;
      for (int j = 0; j < n_sub; ++j) acc += interp(t + (j - 0.5 * (n_sub - 1)) * sub_step);
      double v = acc / n_sub;
      if (n_sub > 1 && !std::isfinite(v)) v = interp(t);  // edges: fall back to the point value
      out.values[n * out.dim + c] = v;
    }
  }
  for (int64_t n = 0; n < n_frames; ++n) {
    bool ok = true;
    for (int c = 0; c < out.dim; ++c) ok = ok && std::isfinite(out.values[n * out.dim + c]);
    out.valid[n] = ok ? 1 : 0;
  }
  return out;
}

}  // namespace speechface::models
