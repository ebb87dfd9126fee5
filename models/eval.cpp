#include "eval.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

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

LipColumns table2_lips(const Model& model, const Table2Config& config) {
  const auto lips = lip_columns(model.point_columns, config.lower_lip, config.upper_lip, config.vertical_axis);
  for (const auto& [idx, name] : {std::pair{lips.lower, lips.lower_name}, std::pair{lips.upper, lips.upper_name}})
    if (idx < 0) throw std::runtime_error("model has no column '" + name + "' (see --lower-lip/--upper-lip/--axis)");
  return lips;
}

UtteranceScore score_utterance(const Model& model, const ControlCalibration& calibration, const SynthResult& syn,
                               const FrameTrajectory& truth, const std::vector<double>& energy_db,
                               const Table2Config& config, const std::string& name) {
  const auto lips = table2_lips(model, config);
  const int c_ll = lips.lower, c_ul = lips.upper;
  SpeechMaskConfig mask_cfg = config.mask;
  mask_cfg.frame_rate_hz = model.analysis.frame_rate_hz;
  auto mask = speech_mask(energy_db, mask_cfg);
  const int64_t n = syn.n_frames;
  for (int64_t t = 0; t < n; ++t) mask[t] = mask[t] && truth.valid[t];
  UtteranceScore s;
  s.utt = name;
  s.n_speech_frames = std::count(mask.begin(), mask.end(), uint8_t{1});
  const int D = model.pca.n_dims;
  double acc = 0;
  int n_ok = 0;
  for (int d = 0; d < D; ++d) {
    const double r = pearson(&syn.points[d], &truth.values[d], n, D, D, mask);
    if (std::isfinite(r)) {
      acc += r;
      ++n_ok;
    }
  }
  s.whole = n_ok ? acc / n_ok : std::numeric_limits<double>::quiet_NaN();
  s.lower = pearson(&syn.points[c_ll], &truth.values[c_ll], n, D, D, mask);
  s.upper = pearson(&syn.points[c_ul], &truth.values[c_ul], n, D, D, mask);
  std::vector<double> ap_syn(n), ap_true(n), jaw(n), aa(n);
  for (int64_t t = 0; t < n; ++t) {
    ap_syn[t] = syn.points[t * D + c_ul] - syn.points[t * D + c_ll];
    ap_true[t] = truth.values[t * D + c_ul] - truth.values[t * D + c_ll];
  }
  s.aperture = pearson(ap_syn.data(), ap_true.data(), n, 1, 1, mask);
  const auto ctl = compute_controls(calibration, config.controls, model.analysis.frame_rate_hz, config.speech_threshold_db,
                                    syn.points.data(), D, energy_db.data(), n);
  for (int64_t t = 0; t < n; ++t) {
    jaw[t] = ctl[t * kNumControls + kJawOpen];
    aa[t] = ctl[t * kNumControls + kVisemeAa];
  }
  s.jaw_open = pearson(jaw.data(), ap_true.data(), n, 1, 1, mask);
  s.viseme_aa = pearson(aa.data(), ap_true.data(), n, 1, 1, mask);
  return s;
}

UtteranceScore mean_score(const std::vector<UtteranceScore>& scores) {
  auto mean_of = [&](double UtteranceScore::*f) {
    double a = 0;
    int k = 0;
    for (const auto& s : scores)
      if (std::isfinite(s.*f)) {
        a += s.*f;
        ++k;
      }
    return k ? a / k : std::numeric_limits<double>::quiet_NaN();
  };
  UtteranceScore m;
  m.utt = "mean";
  m.whole = mean_of(&UtteranceScore::whole);
  m.lower = mean_of(&UtteranceScore::lower);
  m.upper = mean_of(&UtteranceScore::upper);
  m.aperture = mean_of(&UtteranceScore::aperture);
  m.jaw_open = mean_of(&UtteranceScore::jaw_open);
  m.viseme_aa = mean_of(&UtteranceScore::viseme_aa);
  for (const auto& s : scores) m.n_speech_frames += s.n_speech_frames;
  return m;
}

EvalReport evaluate(const Model& model, size_t n, const std::function<TrainUtterance(size_t)>& load,
                    const std::function<std::string(size_t)>& where, const EvalConfig& config) {
  EvalReport rep;
  const auto lips = table2_lips(model, config.table2);
  rep.lower_column = lips.lower_name;
  rep.upper_column = lips.upper_name;
  const auto calibration = calibrate_controls(model, config.table2.lower_lip, config.table2.upper_lip);
  for (size_t i = 0; i < n; ++i) {
    const auto u = load(i);
    if (config.text && u.labels.empty()) throw std::runtime_error(where(i) + ": --text needs labels for " + u.name);
    const auto syn = synthesize(model, u.features, config.text ? &u.labels : nullptr, config.synth);
    rep.utterances.push_back(score_utterance(model, calibration, syn, u.trajectory, u.features.energy_db, config.table2, u.name));
  }
  rep.mean = mean_score(rep.utterances);
  return rep;
}

}  // namespace speechface::models
