// speechface models: face/lip point trajectories brought onto the 60 Hz analysis frame clock.
//
// Sensor CSVs come at 100-500 Hz with missing frames (NaN). Per column: gaps up to max_gap_s with
// tracked samples on both sides are linearly interpolated; longer gaps, and the edges, stay missing.
// Each output frame n (time n / frame_rate) is a one-frame-wide box average of the linearly
// interpolated column, sampled symmetrically about n / frame_rate (anti-aliasing for sensors faster
// than 2x the frame rate; no time shift), or, for slower sensors, the interpolated value itself. Where
// the box reaches past tracked data the point value is used. A frame with any coordinate still
// missing is masked (invalid).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace speechface::models {

struct RawTrajectory {
  std::vector<std::string> columns;  // e.g. UL_x, UL_y, ...
  std::vector<double> time_s;        // n_rows, ascending
  std::vector<double> values;        // n_rows x columns.size(), NaN = not tracked
  int64_t n_rows() const { return static_cast<int64_t>(time_s.size()); }
};

struct FrameTrajectory {
  int dim = 0;
  int64_t n_frames = 0;
  std::vector<double> values;  // n_frames x dim (unspecified where !valid)
  std::vector<uint8_t> valid;  // n_frames
  int64_t n_valid() const;
};

struct ResampleConfig {
  double frame_rate_hz = 60.0;
  double max_gap_s = 0.1;  // interpolate missing runs up to 100 ms; mask longer ones
};

// columns: indices into raw.columns, in output order. n_frames: the output length (from the audio).
FrameTrajectory resample_trajectory(const RawTrajectory& raw, const std::vector<int>& columns,
                                    int64_t n_frames, const ResampleConfig& config);

// Duration covered by a raw trajectory: last time + one sample period.
double trajectory_duration_s(const RawTrajectory& raw);

}  // namespace speechface::models
