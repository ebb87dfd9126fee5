#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dsp/smoother.h"

using namespace speechface::dsp;

TEST(Triangle, HundredMsAtSixtyHzIsFiveTaps) {
  const auto w = triangle_weights(100.0, 60.0);
  ASSERT_EQ(w.size(), 5u);
  const double expect[5] = {1.0 / 3, 2.0 / 3, 1.0, 2.0 / 3, 1.0 / 3};
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(w[i], expect[i], 1e-12);
  EXPECT_EQ(triangle_delay_frames(100.0, 60.0), 2);
  EXPECT_EQ(triangle_delay_frames(33.3, 60.0), 0);  // shorter than two frames: no smoothing, no delay
}

TEST(Triangle, HandWorkedImpulseAndEdges) {
  std::vector<double> x = {0, 0, 0, 0, 0, 3, 0, 0, 0, 0, 0};
  smooth_triangular(x, 1, 100.0, 60.0);
  // Interior weights sum to 3: an impulse of 3 spreads as 1/3, 2/3, 1, 2/3, 1/3.
  EXPECT_NEAR(x[3], 1.0 / 3, 1e-12);
  EXPECT_NEAR(x[4], 2.0 / 3, 1e-12);
  EXPECT_NEAR(x[5], 1.0, 1e-12);
  EXPECT_NEAR(x[7], 1.0 / 3, 1e-12);
  EXPECT_NEAR(x[8], 0.0, 1e-12);
  // At the edge the weights renormalise over the frames that exist: x[1] sees 1/3 of 8/3.
  std::vector<double> e = {0, 0, 0, 3, 0};
  smooth_triangular(e, 1, 100.0, 60.0);
  EXPECT_NEAR(e[1], 3.0 * (1.0 / 3) / (8.0 / 3), 1e-12);
  std::vector<double> c(6, 2.5);  // a constant stays constant, edges included (renormalised)
  smooth_triangular(c, 1, 100.0, 60.0);
  for (double v : c) EXPECT_NEAR(v, 2.5, 1e-12);
}

TEST(CausalTriangle, EqualsCentredTriangleDelayed) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n;
  const int dim = 4, frames = 200;
  std::vector<double> x(dim * frames);
  for (double& v : x) v = n(rng);
  auto centred = x;
  smooth_triangular(centred, dim, 100.0, 60.0);
  CausalTriangular c;
  c.prepare(dim, 100.0, 60.0);
  std::vector<double> out(dim * frames);
  int pose = 0;
  for (int t = 0; t < frames; ++t) {
    const bool emitted = c.push(&x[t * dim], &out[pose * dim]);
    EXPECT_EQ(emitted, t >= c.delay());
    if (emitted) ++pose;
  }
  while (c.flush(&out[pose * dim])) ++pose;
  ASSERT_EQ(pose, frames);
  for (size_t i = 0; i < out.size(); ++i) EXPECT_DOUBLE_EQ(out[i], centred[i]);
}

// The held triangle's pose m-1 after frame m is the centred triangle of the frames up to m with
// frame m+1 replaced by frame m: weights 1:2:3:3 / 9 over m-3..m (100 ms at 60 Hz), one frame of delay.
TEST(HeldTriangle, IsTheCentredTriangleOverTheNewestFrameHeld) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n;
  const int dim = 3, frames = 120;
  std::vector<double> x(dim * frames);
  for (double& v : x) v = n(rng);
  CausalTriangular c;
  c.prepare(dim, 100.0, 60.0, /*held=*/true);
  ASSERT_EQ(c.delay(), 1);
  std::vector<double> out(dim * frames);
  int pose = 0;
  for (int t = 0; t < frames; ++t) {
    const bool emitted = c.push(&x[t * dim], &out[pose * dim]);
    ASSERT_EQ(emitted, t >= 1);
    if (!emitted) continue;
    // Reference: the offline centred triangle on x[0..t] followed by x[t] once more, at pose t-1.
    std::vector<double> held(x.begin(), x.begin() + (t + 1) * dim);
    held.insert(held.end(), x.begin() + t * dim, x.begin() + (t + 1) * dim);
    smooth_triangular(held, dim, 100.0, 60.0);
    for (int d = 0; d < dim; ++d) EXPECT_NEAR(out[pose * dim + d], held[(t - 1) * dim + d], 1e-12) << "pose " << pose;
    if (t >= 3)  // the interior by hand
      for (int d = 0; d < dim; ++d)
        EXPECT_NEAR(out[pose * dim + d], (x[(t - 3) * dim + d] + 2 * x[(t - 2) * dim + d] + 3 * x[(t - 1) * dim + d] + 3 * x[t * dim + d]) / 9, 1e-12);
    ++pose;
  }
  ASSERT_TRUE(c.flush(&out[pose * dim]));  // the last pose: its two future taps both hold frame n-1
  for (int d = 0; d < dim; ++d)
    EXPECT_NEAR(out[pose * dim + d],
                (x[(frames - 3) * dim + d] + 2 * x[(frames - 2) * dim + d] + 3 * x[(frames - 1) * dim + d] + 3 * x[(frames - 1) * dim + d]) / 9, 1e-12);
  EXPECT_FALSE(c.flush(&out[0]));
  CausalTriangular shortest;  // a triangle with no look-ahead to drop stays as it is
  shortest.prepare(1, 33.3, 60.0, true);
  EXPECT_EQ(shortest.delay(), 0);
}

TEST(Spline, ReproducesCubicsAndSmoothsNoise) {
  // A least-squares cubic spline reproduces any cubic exactly.
  const int n = 120;
  std::vector<double> y(n);
  for (int t = 0; t < n; ++t) {
    const double u = t / 60.0;
    y[t] = 1.0 - 2.0 * u + 0.5 * u * u * u;
  }
  auto s = y;
  smooth_spline(s, 1, 100.0, 60.0);
  for (int t = 0; t < n; ++t) EXPECT_NEAR(s[t], y[t], 1e-6);
  // White noise loses most of its power.
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  std::vector<double> z(600);
  double p_in = 0, p_out = 0;
  for (double& v : z) { v = g(rng); p_in += v * v; }
  smooth_spline(z, 1, 100.0, 60.0);
  for (double v : z) p_out += v * v;
  EXPECT_LT(p_out, 0.3 * p_in);
}

TEST(Smoother, ParsesNamesAndRejectsOthers) {
  EXPECT_EQ(parse_smoother("causal-triangular"), SmootherKind::kCausalTriangular);
  EXPECT_EQ(parse_smoother("spline"), SmootherKind::kSpline);
  EXPECT_EQ(parse_smoother("held-triangular"), SmootherKind::kHeldTriangular);
  EXPECT_STREQ(smoother_name(SmootherKind::kHeldTriangular), "held-triangular");
  EXPECT_THROW(parse_smoother("gaussian"), std::invalid_argument);
}
