#include <gtest/gtest.h>

#include <cmath>

#include "models/trajectory.h"

using namespace speechface::models;

namespace {
RawTrajectory ramp(double rate_hz, double seconds) {
  RawTrajectory r;
  r.columns = {"P_x", "P_y"};
  const int n = static_cast<int>(seconds * rate_hz);
  for (int i = 0; i < n; ++i) {
    const double t = i / rate_hz;
    r.time_s.push_back(t);
    r.values.push_back(10.0 * t);       // linear: box average and interpolation are exact
    r.values.push_back(-3.0 + 2.0 * t);
  }
  return r;
}
}  // namespace

TEST(Trajectory, ResamplesLinearMotionExactlyFromAnyRate) {
  for (double rate : {100.0, 145.6, 200.0, 250.0, 500.0}) {
    const auto raw = ramp(rate, 2.0);
    const auto f = resample_trajectory(raw, {1, 0}, 100, {});
    ASSERT_EQ(f.dim, 2);
    for (int n = 1; n < 100; ++n) {
      const double t = n / 60.0;
      if (t > raw.time_s.back() - 0.01) break;
      ASSERT_TRUE(f.valid[n]) << rate << " Hz frame " << n;
      EXPECT_NEAR(f.values[n * 2 + 0], -3.0 + 2.0 * t, 1e-9) << rate;  // columns reordered
      EXPECT_NEAR(f.values[n * 2 + 1], 10.0 * t, 1e-9) << rate;
    }
  }
}

TEST(Trajectory, AbsurdRowRateIsBoundedAndStillExact) {
  // Two rows 3e-11 s apart: the box filter's sample count is capped, so this returns at once.
  RawTrajectory raw;
  raw.columns = {"P_x"};
  raw.time_s = {0.0, 3e-11};
  raw.values = {1.0, 1.0};
  const auto f = resample_trajectory(raw, {0}, 10, {});
  ASSERT_EQ(f.n_frames, 10);
  EXPECT_TRUE(f.valid[0]);
  EXPECT_DOUBLE_EQ(f.values[0], 1.0);
  EXPECT_EQ(f.n_valid(), 1);  // only frame 0 lies inside the samples
  // A ramp at 50 kHz (above the cap) still resamples linear motion exactly.
  const auto fast = ramp(50000.0, 0.2);
  const auto g = resample_trajectory(fast, {0}, 12, {});
  for (int n = 1; n < 11; ++n) EXPECT_NEAR(g.values[n], 10.0 * n / 60.0, 1e-9) << n;
}

TEST(Trajectory, ShortGapsInterpolatedLongGapsMasked) {
  auto raw = ramp(250.0, 2.0);
  // 40 ms gap around 0.5 s (interpolated) and a 300 ms gap from 1.0 s (masked).
  for (size_t i = 0; i < raw.time_s.size(); ++i) {
    const double t = raw.time_s[i];
    if ((t > 0.48 && t < 0.52) || (t >= 1.0 && t < 1.3)) raw.values[i * 2] = NAN;
  }
  const auto f = resample_trajectory(raw, {0, 1}, 125, {});
  EXPECT_TRUE(f.valid[30]);  // 0.5 s
  EXPECT_NEAR(f.values[30 * 2], 5.0, 1e-9);
  for (int n = 61; n <= 77; ++n) EXPECT_FALSE(f.valid[n]) << "frame " << n;  // 1.017 .. 1.283 s
  EXPECT_TRUE(f.valid[80]);
  EXPECT_TRUE(f.valid[119]);   // 1.983 s, before the last sample (1.996 s)
  EXPECT_FALSE(f.valid[121]);  // 2.017 s, past the end of the trajectory: masked
}

TEST(Trajectory, LeadingMissingFramesAreMasked) {
  auto raw = ramp(145.6, 1.0);
  for (int i = 0; i < 6; ++i) raw.values[i * 2] = NAN;  // first 41 ms untracked (as in xrmb)
  const auto f = resample_trajectory(raw, {0, 1}, 60, {});
  EXPECT_FALSE(f.valid[0]);
  EXPECT_FALSE(f.valid[2]);
  EXPECT_TRUE(f.valid[5]);
}
