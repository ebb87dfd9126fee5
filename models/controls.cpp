#include "controls.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "weighter.h"

namespace speechface::models {
namespace {

constexpr const char* kArkit[kNumControls] = {
    "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthStretchLeft", "mouthStretchRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "", "", "", "", ""};
constexpr const char* kVrm1[kNumControls] = {"", "", "", "", "", "", "", "", "", "", "", "", "aa", "ih", "ou", "ee", "oh"};
constexpr const char* kVrm0[kNumControls] = {"", "", "", "", "", "", "", "", "", "", "", "", "A", "I", "U", "E", "O"};
constexpr const char* kMeasures[kNumMeasures] = {"aperture", "width", "protrusion", "upper lip", "lower lip",
                                                 "left corner", "right corner"};
constexpr double kMinSpanMm = 0.1;
// The aperture's rest: lips together, at this quantile of the codewords' apertures. The silence
// response sits higher (breath openings around speech), and opening measured from it throws away
// the near-closures of speech: jawOpen's dev r with the true aperture was 0.009-0.021 below the
// synthesized aperture's; from quantiles 0.15-0.25 it is within 0.002-0.009 (0.2 chosen).
constexpr double kApertureRestQuantile = 0.2;  // a measure that barely moves saturates instead of dividing by ~0
const double kNan = std::numeric_limits<double>::quiet_NaN();

double clamp01(double v) { return v > 0.0 ? (v < 1.0 ? v : 1.0) : 0.0; }  // NaN -> 0

double percentile(std::vector<double> v, double q) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return kNan;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

int control_by_name(const std::string& name) {
  for (int c = 0; c < kNumControls; ++c)
    if (name == kArkit[c] || name == kVrm1[c] || name == kVrm0[c]) return c;
  return -1;
}

}  // namespace

const char* arkit_name(int c) { return c >= 0 && c < kNumControls ? kArkit[c] : ""; }
const char* vrm1_name(int c) { return c >= 0 && c < kNumControls ? kVrm1[c] : ""; }
const char* vrm0_name(int c) { return c >= 0 && c < kNumControls ? kVrm0[c] : ""; }
const char* measure_name(int m) { return m >= 0 && m < kNumMeasures ? kMeasures[m] : ""; }

int point_column(const std::vector<std::string>& cols, const std::string& name) {
  const auto it = std::find(cols.begin(), cols.end(), name);
  return it == cols.end() ? -1 : static_cast<int>(it - cols.begin());
}

std::string vertical_axis(const std::vector<std::string>& cols, const std::string& lower) {
  return point_column(cols, lower + "_z") >= 0 ? "z" : "y";
}

LipColumns lip_columns(const std::vector<std::string>& cols, const std::string& lower, const std::string& upper,
                       const std::string& axis) {
  LipColumns l;
  const std::string a = axis.empty() ? vertical_axis(cols, lower) : axis;
  l.lower_name = lower + "_" + a;
  l.upper_name = upper + "_" + a;
  l.lower = point_column(cols, l.lower_name);
  l.upper = point_column(cols, l.upper_name);
  return l;
}

bool MeasurePoints::has(int m) const {
  switch (m) {
    case kAperture: return ul_v >= 0 && ll_v >= 0;
    case kWidth: return corner_dims >= 2;
    case kProtrusion: return ul_a >= 0 && ll_a >= 0;
    case kUpperLip: return ul_v >= 0;
    case kLowerLip: return ll_v >= 0;
    case kCornerLeft:
    case kCornerRight: return corner_dims >= 2;
    default: return false;
  }
}

MeasurePoints resolve_measure_points(const std::vector<std::string>& cols, const std::string& lower, const std::string& upper) {
  MeasurePoints mp;
  const bool three_d = vertical_axis(cols, lower) == "z";
  const LipColumns lips = lip_columns(cols, lower, upper);
  mp.ul_v = lips.upper;
  mp.ll_v = lips.lower;
  mp.ul_a = point_column(cols, upper + "_x");
  mp.ll_a = point_column(cols, lower + "_x");
  if (three_d) {
    mp.ul_lat = point_column(cols, upper + "_y");
    mp.ll_lat = point_column(cols, lower + "_y");
  }
  const char* axes[3] = {"_x", "_y", "_z"};
  int n = 0;
  for (int a = 0; a < (three_d ? 3 : 2); ++a) {
    const int l = point_column(cols, std::string("LC") + axes[a]), r = point_column(cols, std::string("RC") + axes[a]);
    if (l < 0 || r < 0) break;
    mp.lc[a] = l;
    mp.rc[a] = r;
    ++n;
  }
  mp.corner_dims = n >= 2 ? n : 0;
  return mp;
}

void compute_measures(const MeasurePoints& mp, const double* p, double* m) noexcept {
  for (int k = 0; k < kNumMeasures; ++k) m[k] = kNan;
  if (mp.has(kAperture)) m[kAperture] = p[mp.ul_v] - p[mp.ll_v];      // UL - LL, vertical
  if (mp.has(kUpperLip)) m[kUpperLip] = p[mp.ul_v];
  if (mp.has(kLowerLip)) m[kLowerLip] = p[mp.ll_v];
  if (mp.has(kProtrusion)) m[kProtrusion] = 0.5 * (p[mp.ul_a] + p[mp.ll_a]);  // mean anterior of UL, LL
  if (mp.corner_dims >= 2) {
    double d2 = 0.0;
    for (int a = 0; a < mp.corner_dims; ++a) d2 += (p[mp.lc[a]] - p[mp.rc[a]]) * (p[mp.lc[a]] - p[mp.rc[a]]);
    m[kWidth] = std::sqrt(d2);  // LC-RC distance
    if (mp.corner_dims == 3 && mp.ul_lat >= 0 && mp.ll_lat >= 0) {
      const double mid = 0.5 * (p[mp.ul_lat] + p[mp.ll_lat]);  // lateral midline of the lips
      m[kCornerLeft] = std::abs(p[mp.lc[1]] - mid);
      m[kCornerRight] = std::abs(p[mp.rc[1]] - mid);
    } else {
      m[kCornerLeft] = m[kCornerRight] = 0.5 * m[kWidth];
    }
  }
}

ControlCalibration calibrate_controls(const Model& model, const std::string& lower, const std::string& upper) {
  ControlCalibration c;
  c.points = resolve_measure_points(model.point_columns, lower, upper);
  const auto& cb = model.codebook;
  const int64_t n = cb.n_codewords();
  const int D = model.pca.n_dims, K = model.pca.n_components;
  std::vector<double> pcs(static_cast<size_t>(K)), pts(static_cast<size_t>(D)), m(kNumMeasures);
  std::vector<std::vector<double>> per_measure(kNumMeasures);
  for (auto& v : per_measure) v.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    for (int k = 0; k < K; ++k) pcs[k] = cb.pcs[static_cast<size_t>(i) * cb.n_pcs + k];
    model.pca.reconstruct(pcs.data(), pts.data());
    compute_measures(c.points, pts.data(), m.data());
    for (int k = 0; k < kNumMeasures; ++k) per_measure[k].push_back(m[k]);
  }
  // Rest: the pose this model synthesizes for a silent frame (the analyser's silence LSFs through the
  // default weighter), so that silence maps to neutral by construction.
  std::vector<double> rest(kNumMeasures, kNan);
  if (n > 0 && !model.pca.mean.empty()) {
    dsp::LsfAnalyzer an;
    an.prepare(model.analysis);
    std::vector<float> zeros(static_cast<size_t>(model.analysis.window_samples() + 1), 0.0f);
    std::vector<double> lsf(static_cast<size_t>(model.analysis.lpc_order));
    double e, e_lpc;
    an.analyze(zeros.data(), lsf.data(), &e, &e_lpc);
    Weighter w;
    w.prepare(cb, WeighterConfig{});
    w.process(lsf.data(), energy_norm(e_lpc, model.energy_ref_db), nullptr, 0, pcs.data());  // silence, as live sees it
    model.pca.reconstruct(pcs.data(), pts.data());
    compute_measures(c.points, pts.data(), rest.data());
  }
  for (int k = 0; k < kNumMeasures; ++k) {
    c.lo[k] = percentile(per_measure[k], 0.05);
    c.hi[k] = percentile(per_measure[k], 0.95);
    c.rest[k] = k == kAperture ? percentile(per_measure[k], kApertureRestQuantile)
                : std::isfinite(rest[k]) ? rest[k] : percentile(per_measure[k], 0.5);
    c.supported[k] = c.points.has(k) && std::isfinite(c.lo[k]) && std::isfinite(c.hi[k]) && std::isfinite(c.rest[k]);
    if (!c.supported[k]) continue;
    // rest inside [lo, hi] with at least kMinSpanMm each side
    c.rest[k] = std::clamp(c.rest[k], c.lo[k], c.hi[k]);
    c.lo[k] = std::min(c.lo[k], c.rest[k] - kMinSpanMm);
    c.hi[k] = std::max(c.hi[k], c.rest[k] + kMinSpanMm);
  }
  const bool ap = c.supported[kAperture], wide = c.supported[kWidth], pro = c.supported[kProtrusion];
  const bool round = pro || wide;
  auto& s = c.control_supported;
  s[kJawOpen] = s[kMouthClose] = ap;
  s[kMouthFunnel] = s[kMouthPucker] = ap && round;
  s[kMouthStretchLeft] = s[kMouthStretchRight] = s[kMouthSmileLeft] = s[kMouthSmileRight] = ap && wide;
  s[kMouthLowerDownLeft] = s[kMouthLowerDownRight] = c.supported[kLowerLip];
  s[kMouthUpperUpLeft] = s[kMouthUpperUpRight] = c.supported[kUpperLip];
  s[kVisemeAa] = ap;
  s[kVisemeIh] = s[kVisemeEe] = ap && wide;
  s[kVisemeOu] = s[kVisemeOh] = ap && round;
  return c;
}

std::string describe_support(const ControlCalibration& c) {
  std::string s = "measures:";
  for (int k = 0; k < kNumMeasures; ++k)
    if (c.supported[k]) s += std::string(" ") + kMeasures[k];
  std::string missing;
  for (int k = 0; k < kNumControls; ++k)
    if (!c.control_supported[k]) missing += std::string(" ") + (is_viseme(k) ? kVrm1[k] : kArkit[k]);
  int n_on = 0;
  for (int k = 0; k < kNumControls; ++k) n_on += c.control_supported[k];
  s += "; controls: " + std::to_string(n_on) + " of " + std::to_string(kNumControls) +
       (missing.empty() ? std::string("") : " (unsupported:" + missing + ")");
  s += "; mouthRollLower/Upper are not sent (no point set measures lip roll)";
  return s;
}

ControlsConfig parse_controls_config(const std::string& text, const std::string& source) {
  ControlsConfig cfg;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw std::runtime_error(source + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw std::runtime_error(source + ": expected a JSON object with gain / smoothing_ms / rename");
  for (const auto& [section, body] : j.items()) {
    if (section != "gain" && section != "smoothing_ms" && section != "rename")
      throw std::runtime_error(source + ": unknown key '" + section + "' (expected gain, smoothing_ms, rename)");
    if (!body.is_object()) throw std::runtime_error(source + ": '" + section + "' must be an object of control names");
    for (const auto& [name, v] : body.items()) {
      const int c = control_by_name(name);
      const std::string where = source + ": " + section + "." + name;
      if (c < 0) throw std::runtime_error(where + ": unknown control (ARKit, VRM1 or VRM0 name)");
      if (section == "rename") {
        if (!v.is_string() || v.get<std::string>().empty() || v.get<std::string>().size() > 64)
          throw std::runtime_error(where + ": expected a name of 1-64 characters");
        cfg.rename[c] = v.get<std::string>();
        continue;
      }
      if (!v.is_number()) throw std::runtime_error(where + ": expected a number");
      const double x = v.get<double>();
      const double hi = section == "gain" ? 10.0 : 1000.0;
      if (!(x >= 0.0 && x <= hi)) throw std::runtime_error(where + ": " + std::to_string(x) + " outside [0, " + std::to_string(static_cast<int>(hi)) + "]");
      (section == "gain" ? cfg.gain : cfg.smoothing_ms)[c] = x;
    }
  }
  return cfg;
}

void ControlMapper::prepare(const ControlCalibration& calibration, const ControlsConfig& config, double frame_rate_hz,
                            double speech_threshold_db) {
  cal_ = calibration;
  cfg_ = config;
  gate_hi_db_ = speech_threshold_db;
  for (int c = 0; c < kNumControls; ++c)  // one-pole: y += alpha (x - y), alpha = 1 - exp(-T / tau)
    alpha_[c] = cfg_.smoothing_ms[c] > 0 ? 1.0 - std::exp(-1000.0 / (frame_rate_hz * cfg_.smoothing_ms[c])) : 1.0;
  state_.fill(0.0);
}

void ControlMapper::map(const double* points, double energy_db, float* out) noexcept {
  double m[kNumMeasures];
  compute_measures(cal_.points, points, m);
  const auto& c = cal_;
  auto up = [&](int k) { return c.supported[k] ? clamp01((m[k] - c.rest[k]) / (c.hi[k] - c.rest[k])) : 0.0; };    // rest -> p95
  auto down = [&](int k) { return c.supported[k] ? clamp01((c.rest[k] - m[k]) / (c.rest[k] - c.lo[k])) : 0.0; };  // rest -> p5
  const double open = up(kAperture);                // lips apart beyond rest
  const double closed = down(kAperture);            // lips pressed beyond rest (bilabials)
  const double spread = up(kWidth);                 // corners apart (smile, ee)
  const double narrow = down(kWidth);               // corners together (rounding)
  const double protrude = up(kProtrusion);          // lips forward (rounding)
  const double round = std::max(protrude, narrow);
  const double spread_l = c.supported[kCornerLeft] ? up(kCornerLeft) : spread;
  const double spread_r = c.supported[kCornerRight] ? up(kCornerRight) : spread;
  // Speech gate: 1 above the speech threshold, 0 at gate_below_db under it (silence -> neutral).
  const double gate = std::isfinite(energy_db) ? clamp01((energy_db - gate_hi_db_ + cfg_.gate_below_db) / cfg_.gate_below_db) : 0.0;
  double v[kNumControls];
  v[kJawOpen] = open;                               // jawOpen = open
  v[kMouthClose] = closed;                          // mouthClose = closed
  v[kMouthFunnel] = round * open;                   // mouthFunnel = round x open
  v[kMouthPucker] = round * (1.0 - open);           // mouthPucker = round x (1 - open)
  v[kMouthStretchLeft] = spread_l * open;           // mouthStretch_s = spread_s x open
  v[kMouthStretchRight] = spread_r * open;
  v[kMouthSmileLeft] = spread_l * (1.0 - open);     // mouthSmile_s = spread_s x (1 - open)
  v[kMouthSmileRight] = spread_r * (1.0 - open);
  v[kMouthLowerDownLeft] = v[kMouthLowerDownRight] = down(kLowerLip);  // lower lip below rest
  v[kMouthUpperUpLeft] = v[kMouthUpperUpRight] = up(kUpperLip);        // upper lip above rest
  v[kVisemeAa] = open * (1.0 - round) * (1.0 - spread);  // aa = open, neutral width
  v[kVisemeIh] = spread * (1.0 - open);             // ih = wide, small opening
  v[kVisemeOu] = round * (1.0 - open);              // ou = rounded, small opening
  v[kVisemeEe] = spread * open;                     // ee = wide, opening
  v[kVisemeOh] = round * open;                      // oh = rounded, opening
  for (int k = 0; k < kNumControls; ++k) {
    const double x = c.control_supported[k] ? clamp01(v[k] * gate * cfg_.gain[k]) : 0.0;
    state_[k] += alpha_[k] * (x - state_[k]);
    if (!std::isfinite(state_[k])) state_[k] = 0.0;
    out[k] = static_cast<float>(clamp01(state_[k]));
  }
}

std::vector<float> compute_controls(const ControlCalibration& calibration, const ControlsConfig& config, double frame_rate_hz,
                                    double speech_threshold_db, const double* points, int n_dims, const double* energy_db,
                                    int64_t n_frames) {
  ControlMapper mapper;
  mapper.prepare(calibration, config, frame_rate_hz, speech_threshold_db);
  std::vector<float> out(static_cast<size_t>(n_frames) * kNumControls);
  for (int64_t t = 0; t < n_frames; ++t) mapper.map(points + t * n_dims, energy_db[t], &out[static_cast<size_t>(t) * kNumControls]);
  return out;
}

}  // namespace speechface::models
