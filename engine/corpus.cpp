#include "corpus.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace speechface::engine {

std::vector<io::ManifestRow> read_manifests(const std::vector<std::string>& paths) {
  std::vector<io::ManifestRow> rows;
  for (const auto& p : paths) {
    auto r = io::read_manifest(p);
    rows.insert(rows.end(), r.begin(), r.end());
  }
  if (rows.empty()) throw std::runtime_error("no utterances: give at least one --manifest");
  return rows;
}

std::vector<std::string> common_columns(const std::vector<io::ManifestRow>& rows, const Note& note) {
  std::vector<std::string> common;
  std::vector<std::string> dropped;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto raw = io::read_trajectory_csv(rows[i].trajectory);
    if (i == 0) {
      common = raw.columns;
      continue;
    }
    std::vector<std::string> keep;
    for (const auto& c : common) {
      if (std::find(raw.columns.begin(), raw.columns.end(), c) != raw.columns.end()) keep.push_back(c);
      else dropped.push_back(c + " (absent in " + rows[i].trajectory + ")");
    }
    common.swap(keep);
  }
  if (note)
    for (const auto& d : dropped) note("note: dropping column " + d);
  if (common.empty()) throw std::runtime_error("the trajectories share no point columns");
  return common;
}

dsp::Features analyze_audio_file(const std::string& path, const dsp::AnalysisConfig& analysis, const Note& note) {
  io::AudioInfo info;
  const auto samples = io::read_audio(path, analysis.sample_rate_hz, &info);
  if (note && info.n_nonfinite) note("warning: " + path + ": " + std::to_string(info.n_nonfinite) + " NaN/Inf samples replaced by 0");
  if (note && info.n_clipped > 100) note("warning: " + path + ": " + std::to_string(info.n_clipped) + " clipped samples");
  auto f = dsp::analyze_signal(samples, analysis);
  if (f.n_frames == 0) throw std::runtime_error(path + ": audio is shorter than one frame");
  return f;
}

models::Labels load_labels_checked(const std::string& path, double audio_duration_s) {
  auto labels = io::read_labels(path);
  if (labels.end_s.back() > audio_duration_s + 0.5)
    throw std::runtime_error(path + ": labels end at " + std::to_string(labels.end_s.back()) + " s, past the audio's " +
                             std::to_string(audio_duration_s) + " s");
  return labels;
}

models::TrainUtterance load_utterance(const io::ManifestRow& row, const std::vector<std::string>& columns,
                                      const CorpusConfig& config, const Note& note) {
  models::TrainUtterance u;
  u.name = row.utt;
  u.features = analyze_audio_file(row.audio, config.analysis, note);
  const auto raw = io::read_trajectory_csv(row.trajectory);
  std::vector<int> idx;
  for (const auto& c : columns) {
    auto it = std::find(raw.columns.begin(), raw.columns.end(), c);
    if (it == raw.columns.end()) throw std::runtime_error(row.trajectory + ": missing column '" + c + "' that the model needs");
    idx.push_back(static_cast<int>(it - raw.columns.begin()));
  }
  const double audio_s = static_cast<double>(u.features.n_frames) / config.analysis.frame_rate_hz;
  const double traj_s = models::trajectory_duration_s(raw);
  if (std::fabs(audio_s - traj_s) > config.max_length_mismatch_s)
    throw std::runtime_error(row.trajectory + ": trajectory lasts " + std::to_string(traj_s) + " s but its audio " + row.audio +
                             " lasts " + std::to_string(audio_s) + " s (more than " +
                             std::to_string(config.max_length_mismatch_s) + " s apart)");
  if (note && std::fabs(audio_s - traj_s) > 0.05)
    note("note: " + row.utt + ": audio " + std::to_string(audio_s).substr(0, 5) + " s, trajectory " +
         std::to_string(traj_s).substr(0, 5) + " s: frames without trajectory are masked");
  u.trajectory = models::resample_trajectory(raw, idx, u.features.n_frames, config.resample);
  if (!row.labels.empty()) u.labels = load_labels_checked(row.labels, audio_s);
  return u;
}

EvalReport evaluate(const models::Model& model, const std::vector<io::ManifestRow>& rows, const EvalConfig& config,
                    const Note& note) {
  EvalReport rep;
  const auto& cols = model.point_columns;
  std::string axis = config.vertical_axis;
  if (axis.empty()) {
    axis = std::find(cols.begin(), cols.end(), config.lower_lip + "_z") != cols.end() ? "z" : "y";
  }
  rep.lower_column = config.lower_lip + "_" + axis;
  rep.upper_column = config.upper_lip + "_" + axis;
  auto col_index = [&](const std::string& name) -> int {
    auto it = std::find(cols.begin(), cols.end(), name);
    if (it == cols.end()) throw std::runtime_error("model has no column '" + name + "' (see --lower-lip/--upper-lip/--axis)");
    return static_cast<int>(it - cols.begin());
  };
  const int c_ll = col_index(rep.lower_column), c_ul = col_index(rep.upper_column);
  const auto calibration = models::calibrate_controls(model, config.lower_lip, config.upper_lip);
  CorpusConfig cc;
  cc.analysis = model.analysis;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  models::SpeechMaskConfig mask_cfg = config.mask;
  mask_cfg.frame_rate_hz = model.analysis.frame_rate_hz;
  for (const auto& row : rows) {
    auto u = load_utterance(row, cols, cc, note);
    if (config.text && u.labels.empty()) throw std::runtime_error(row.manifest + ":" + std::to_string(row.line) + ": --text needs labels for " + row.utt);
    const auto syn = models::synthesize(model, u.features, config.text ? &u.labels : nullptr, config.synth);
    auto mask = models::speech_mask(u.features.energy_db, mask_cfg);
    for (int64_t t = 0; t < u.features.n_frames; ++t) mask[t] = mask[t] && u.trajectory.valid[t];
    models::UtteranceScore s;
    s.utt = row.utt;
    s.n_speech_frames = std::count(mask.begin(), mask.end(), uint8_t{1});
    const int D = model.pca.n_dims;
    const int64_t n = u.features.n_frames;
    double acc = 0;
    int n_ok = 0;
    for (int d = 0; d < D; ++d) {
      const double r = models::pearson(&syn.points[d], &u.trajectory.values[d], n, D, D, mask);
      if (std::isfinite(r)) { acc += r; ++n_ok; }
    }
    s.whole = n_ok ? acc / n_ok : nan;
    s.lower = models::pearson(&syn.points[c_ll], &u.trajectory.values[c_ll], n, D, D, mask);
    s.upper = models::pearson(&syn.points[c_ul], &u.trajectory.values[c_ul], n, D, D, mask);
    std::vector<double> ap_syn(n), ap_true(n);
    for (int64_t t = 0; t < n; ++t) {
      ap_syn[t] = syn.points[t * D + c_ul] - syn.points[t * D + c_ll];
      ap_true[t] = u.trajectory.values[t * D + c_ul] - u.trajectory.values[t * D + c_ll];
    }
    s.aperture = models::pearson(ap_syn.data(), ap_true.data(), n, 1, 1, mask);
    const auto ctl = models::compute_controls(calibration, config.controls, model.analysis.frame_rate_hz,
                                              config.speech_threshold_db, syn.points.data(), D, u.features.energy_db.data(), n);
    std::vector<double> jaw(n), aa(n);
    for (int64_t t = 0; t < n; ++t) {
      jaw[t] = ctl[t * models::kNumControls + models::kJawOpen];
      aa[t] = ctl[t * models::kNumControls + models::kVisemeAa];
    }
    s.jaw_open = models::pearson(jaw.data(), ap_true.data(), n, 1, 1, mask);
    s.viseme_aa = models::pearson(aa.data(), ap_true.data(), n, 1, 1, mask);
    rep.utterances.push_back(s);
  }
  auto mean_of = [&](double models::UtteranceScore::*f) {
    double a = 0; int k = 0;
    for (const auto& s : rep.utterances) if (std::isfinite(s.*f)) { a += s.*f; ++k; }
    return k ? a / k : nan;
  };
  rep.mean.utt = "mean";
  rep.mean.whole = mean_of(&models::UtteranceScore::whole);
  rep.mean.lower = mean_of(&models::UtteranceScore::lower);
  rep.mean.upper = mean_of(&models::UtteranceScore::upper);
  rep.mean.aperture = mean_of(&models::UtteranceScore::aperture);
  rep.mean.jaw_open = mean_of(&models::UtteranceScore::jaw_open);
  rep.mean.viseme_aa = mean_of(&models::UtteranceScore::viseme_aa);
  for (const auto& s : rep.utterances) rep.mean.n_speech_frames += s.n_speech_frames;
  return rep;
}

}  // namespace speechface::engine
