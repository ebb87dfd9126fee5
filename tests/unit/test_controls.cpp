// Avatar controls: hand-made poses map to the expected ARKit blendshapes and VRM visemes; weights
// stay finite and in [0, 1] for silence, clipping, noise and NaN; the calibration of the built-in
// model is sane; the controls config is parsed strictly.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "models/controls.h"
#include "models/model.h"
#include "models/synth.h"

using namespace speechface;
using namespace speechface::models;

namespace {
const std::vector<std::string> kCols = {"UL_x", "UL_y", "UL_z", "LL_x", "LL_y", "LL_z",
                                        "LC_x", "LC_y", "LC_z", "RC_x", "RC_y", "RC_z"};

// A pose: aperture (UL_z - LL_z), half width (corners at +-w laterally), protrusion (lips' x).
std::vector<double> pose(double aperture, double half_width, double protrusion) {
  return {protrusion, 0, aperture / 2, protrusion, 0, -aperture / 2, 0, half_width, 0, 0, -half_width, 0};
}

// Rest: aperture 2, half width 25, protrusion 10; spans: aperture 0..12, half width 21..29, protrusion 8..14.
ControlCalibration hand_calibration() {
  ControlCalibration c;
  c.points = resolve_measure_points(kCols);
  double m_rest[kNumMeasures], m_lo[kNumMeasures], m_hi[kNumMeasures];
  compute_measures(c.points, pose(2, 25, 10).data(), m_rest);
  compute_measures(c.points, pose(0, 21, 8).data(), m_lo);
  compute_measures(c.points, pose(12, 29, 14).data(), m_hi);
  for (int k = 0; k < kNumMeasures; ++k) {
    c.rest[k] = m_rest[k];
    c.lo[k] = m_lo[k];
    c.hi[k] = m_hi[k];
    c.supported[k] = true;
  }
  // upper / lower lip: lo/hi as the poses give them (UL up with opening, LL down)
  c.lo[kLowerLip] = -6;
  c.hi[kLowerLip] = 0;
  c.lo[kUpperLip] = 0;
  c.hi[kUpperLip] = 6;
  c.control_supported.fill(true);
  return c;
}

std::array<float, kNumControls> map_pose(const std::vector<double>& p, double energy_db = -20.0) {
  ControlMapper m;
  m.prepare(hand_calibration(), ControlsConfig{}, 60.0, -45.0);
  std::array<float, kNumControls> out{};
  m.map(p.data(), energy_db, out.data());
  return out;
}
}  // namespace

TEST(Controls, MeasuresOfAHandMadePose) {
  const auto mp = resolve_measure_points(kCols);
  double m[kNumMeasures];
  compute_measures(mp, pose(8, 25, 11).data(), m);
  EXPECT_DOUBLE_EQ(m[kAperture], 8);
  EXPECT_DOUBLE_EQ(m[kWidth], 50);
  EXPECT_DOUBLE_EQ(m[kProtrusion], 11);
  EXPECT_DOUBLE_EQ(m[kCornerLeft], 25);
  EXPECT_DOUBLE_EQ(m[kUpperLip], 4);
  EXPECT_DOUBLE_EQ(m[kLowerLip], -4);
}

TEST(Controls, RestIsNeutral) {
  for (float v : map_pose(pose(2, 25, 10))) EXPECT_EQ(v, 0.0f);
}

TEST(Controls, OpenMouthIsJawOpenAndAa) {
  const auto c = map_pose(pose(12, 25, 10));
  EXPECT_NEAR(c[kJawOpen], 1.0, 1e-6);
  EXPECT_NEAR(c[kVisemeAa], 1.0, 1e-6);
  EXPECT_EQ(c[kMouthClose], 0.0f);
  EXPECT_EQ(c[kMouthPucker], 0.0f);
  EXPECT_EQ(c[kVisemeIh], 0.0f);
  EXPECT_EQ(c[kVisemeOu], 0.0f);
  const auto half = map_pose(pose(7, 25, 10));
  EXPECT_NEAR(half[kJawOpen], 0.5, 1e-6);
}

TEST(Controls, ClosedLipsAreMouthClose) {
  const auto c = map_pose(pose(0, 25, 10));
  EXPECT_NEAR(c[kMouthClose], 1.0, 1e-6);
  EXPECT_EQ(c[kJawOpen], 0.0f);
  EXPECT_EQ(c[kVisemeAa], 0.0f);
}

TEST(Controls, WideLipsAreSmileAndIh) {
  const auto c = map_pose(pose(2, 29, 10));
  EXPECT_NEAR(c[kMouthSmileLeft], 1.0, 1e-6);
  EXPECT_NEAR(c[kMouthSmileRight], 1.0, 1e-6);
  EXPECT_NEAR(c[kVisemeIh], 1.0, 1e-6);
  EXPECT_EQ(c[kVisemeAa], 0.0f);
  EXPECT_EQ(c[kMouthPucker], 0.0f);
  const auto open_wide = map_pose(pose(12, 29, 10));
  EXPECT_NEAR(open_wide[kVisemeEe], 1.0, 1e-6);
  EXPECT_NEAR(open_wide[kMouthStretchLeft], 1.0, 1e-6);
  EXPECT_EQ(open_wide[kVisemeAa], 0.0f) << "wide is not aa";
}

TEST(Controls, RoundedLipsArePuckerAndOu) {
  const auto c = map_pose(pose(2, 21, 14));  // narrow and protruded, small opening
  EXPECT_NEAR(c[kMouthPucker], 1.0, 1e-6);
  EXPECT_NEAR(c[kVisemeOu], 1.0, 1e-6);
  EXPECT_EQ(c[kVisemeAa], 0.0f);
  EXPECT_EQ(c[kVisemeIh], 0.0f);
  const auto oh = map_pose(pose(7, 23, 12));  // mid opening, rounded
  EXPECT_GT(oh[kVisemeOh], 0.2);
  EXPECT_GT(oh[kMouthFunnel], 0.2);
  EXPECT_GT(oh[kVisemeOh], oh[kVisemeIh]);
}

TEST(Controls, SilenceGatesEverythingToNeutral) {
  for (float v : map_pose(pose(12, 29, 14), -120.0)) EXPECT_EQ(v, 0.0f);
  const auto half = map_pose(pose(12, 25, 10), -50.0);  // halfway down the 10 dB gate
  EXPECT_NEAR(half[kJawOpen], 0.5, 1e-6);
  std::vector<double> nan_pose(kCols.size(), NAN);
  for (float v : map_pose(nan_pose)) EXPECT_EQ(v, 0.0f);
  for (float v : map_pose(pose(12, 25, 10), NAN)) EXPECT_EQ(v, 0.0f);
}

TEST(Controls, GainClipsAndSmoothingLags) {
  ControlsConfig cfg;
  cfg.gain[kJawOpen] = 2.0;
  cfg.smoothing_ms[kVisemeAa] = 50.0;
  ControlMapper m;
  m.prepare(hand_calibration(), cfg, 60.0, -45.0);
  std::array<float, kNumControls> out{};
  const auto p = pose(7, 25, 10);  // jawOpen 0.5 before gain
  m.map(p.data(), -20, out.data());
  EXPECT_NEAR(out[kJawOpen], 1.0, 1e-6) << "0.5 x 2";
  const double alpha = 1.0 - std::exp(-1000.0 / (60.0 * 50.0));
  EXPECT_NEAR(out[kVisemeAa], 0.5 * alpha, 1e-6) << "one-pole step response, first frame";
  for (int i = 0; i < 200; ++i) m.map(p.data(), -20, out.data());
  EXPECT_NEAR(out[kVisemeAa], 0.5, 1e-4);
}

TEST(Controls, ConfigIsParsedStrictly) {
  const auto c = parse_controls_config(R"({"gain": {"jawOpen": 1.5, "A": 0.5}, "smoothing_ms": {"oh": 20},
                                           "rename": {"jawOpen": "JawOpen"}})", "cfg.json");
  EXPECT_DOUBLE_EQ(c.gain[kJawOpen], 1.5);
  EXPECT_DOUBLE_EQ(c.gain[kVisemeAa], 0.5);
  EXPECT_DOUBLE_EQ(c.smoothing_ms[kVisemeOh], 20);
  EXPECT_EQ(c.rename[kJawOpen], "JawOpen");
  auto fails = [](const std::string& text, const std::string& what) {
    try {
      parse_controls_config(text, "cfg.json");
      ADD_FAILURE() << "accepted " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  fails("{", "cfg.json: not valid JSON");
  fails(R"({"gain": {"jawOpn": 1}})", "gain.jawOpn: unknown control");
  fails(R"({"gain": {"jawOpen": -1}})", "outside [0, 10]");
  fails(R"({"gain": {"jawOpen": "x"}})", "expected a number");
  fails(R"({"colour": {}})", "unknown key 'colour'");
  fails(R"({"rename": {"jawOpen": ""}})", "1-64 characters");
}

TEST(Controls, PointSetsWithoutCornersSupportWhatTheyCan) {
  const std::vector<std::string> two_d = {"UL_x", "UL_y", "LL_x", "LL_y", "TT_x", "TT_y"};
  const auto mp = resolve_measure_points(two_d);
  EXPECT_TRUE(mp.has(kAperture));
  EXPECT_TRUE(mp.has(kProtrusion));
  EXPECT_FALSE(mp.has(kWidth));
  double m[kNumMeasures];
  const std::vector<double> p = {10, 3, 10, -3, 0, 0};
  compute_measures(mp, p.data(), m);
  EXPECT_DOUBLE_EQ(m[kAperture], 6) << "y is vertical in 2-D sets";
  EXPECT_TRUE(std::isnan(m[kWidth]));
}

// The built-in model: calibration inside the codebook's range; silence, clipping, noise and a
// tone through synthesis give finite weights in [0, 1], and silence gives exactly neutral.
TEST(Controls, BuiltinModelWeightsStayInRangeForAnyInput) {
  const auto model = load_model(std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm");
  const auto cal = calibrate_controls(model);
  for (int k = 0; k < kNumMeasures; ++k) {
    ASSERT_TRUE(cal.supported[k]) << measure_name(k);
    EXPECT_LT(cal.lo[k], cal.rest[k]) << measure_name(k);
    EXPECT_LT(cal.rest[k], cal.hi[k]) << measure_name(k);
  }
  for (int c = 0; c < kNumControls; ++c) EXPECT_TRUE(cal.control_supported[c]) << c;
  EXPECT_GT(cal.hi[kAperture] - cal.lo[kAperture], 3.0) << "the speakers opened their mouths by more than 3 mm";
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.3f);
  const int n = 16000 * 2;
  std::vector<std::vector<float>> inputs(4, std::vector<float>(n));
  for (int i = 0; i < n; ++i) {
    inputs[0][i] = 0.0f;                                    // silence
    inputs[1][i] = (i / 40) % 2 ? 1.0f : -1.0f;             // clipped square wave
    inputs[2][i] = std::clamp(noise(rng), -1.0f, 1.0f);    // loud noise
    inputs[3][i] = 0.5f * std::sin(2 * M_PI * 440.0 * i / 16000.0);  // a pure tone
  }
  SynthConfig sc;
  sc.smoother = dsp::SmootherKind::kCausalTriangular;
  for (size_t s = 0; s < inputs.size(); ++s) {
    const auto f = dsp::analyze_signal(inputs[s], model.analysis);
    const auto r = synthesize(model, f, nullptr, sc);
    const auto ctl = compute_controls(cal, ControlsConfig{}, 60.0, -45.0, r.points.data(), r.n_dims, f.energy_db.data(), r.n_frames);
    ASSERT_EQ(ctl.size(), static_cast<size_t>(r.n_frames) * kNumControls);
    for (float v : ctl) {
      ASSERT_TRUE(std::isfinite(v)) << "input " << s;
      ASSERT_GE(v, 0.0f) << "input " << s;
      ASSERT_LE(v, 1.0f) << "input " << s;
      if (s == 0) ASSERT_EQ(v, 0.0f) << "silence is neutral";
    }
  }
}
