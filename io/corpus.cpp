#include "corpus.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace speechface::io {

std::vector<ManifestRow> read_manifests(const std::vector<std::string>& paths) {
  std::vector<ManifestRow> rows;
  for (const auto& p : paths) {
    auto r = read_manifest(p);
    rows.insert(rows.end(), r.begin(), r.end());
  }
  if (rows.empty()) throw std::runtime_error("no utterances: give at least one --manifest");
  return rows;
}

std::vector<std::string> common_columns(const std::vector<ManifestRow>& rows, const Note& note) {
  std::vector<std::string> common;
  std::vector<std::string> dropped;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto raw = read_trajectory_csv(rows[i].trajectory);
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
  AudioInfo info;
  const auto samples = read_audio(path, analysis.sample_rate_hz, &info);
  if (note && info.n_nonfinite) note("warning: " + path + ": " + std::to_string(info.n_nonfinite) + " NaN/Inf samples replaced by 0");
  if (note && info.n_clipped > 100) note("warning: " + path + ": " + std::to_string(info.n_clipped) + " clipped samples");
  auto f = dsp::analyze_signal(samples, analysis);
  if (f.n_frames == 0) throw std::runtime_error(path + ": audio is shorter than one frame");
  return f;
}

models::Labels load_labels_checked(const std::string& path, double audio_duration_s) {
  auto labels = read_labels(path);
  if (labels.end_s.back() > audio_duration_s + 0.5)
    throw std::runtime_error(path + ": labels end at " + std::to_string(labels.end_s.back()) + " s, past the audio's " +
                             std::to_string(audio_duration_s) + " s");
  return labels;
}

models::TrainUtterance load_utterance(const ManifestRow& row, const std::vector<std::string>& columns,
                                      const CorpusConfig& config, const Note& note) {
  models::TrainUtterance u;
  u.name = row.utt;
  u.features = analyze_audio_file(row.audio, config.analysis, note);
  const auto raw = read_trajectory_csv(row.trajectory);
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

EvalReport evaluate(const models::Model& model, const std::vector<ManifestRow>& rows, const EvalConfig& config,
                    const Note& note) {
  EvalReport rep;
  const auto lips = models::table2_lips(model, config.table2);
  rep.lower_column = lips.lower_name;
  rep.upper_column = lips.upper_name;
  const auto calibration = models::calibrate_controls(model, config.table2.lower_lip, config.table2.upper_lip);
  CorpusConfig cc;
  cc.analysis = model.analysis;
  for (const auto& row : rows) {
    auto u = load_utterance(row, model.point_columns, cc, note);
    if (config.text && u.labels.empty()) throw std::runtime_error(row.manifest + ":" + std::to_string(row.line) + ": --text needs labels for " + row.utt);
    const auto syn = models::synthesize(model, u.features, config.text ? &u.labels : nullptr, config.synth);
    rep.utterances.push_back(models::score_utterance(model, calibration, syn, u.trajectory, u.features.energy_db, config.table2, row.utt));
  }
  rep.mean = models::mean_score(rep.utterances);
  return rep;
}

}  // namespace speechface::io
