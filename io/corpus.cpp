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

namespace {
// A file already at the analysis rate, analysed as it decodes: no whole-file buffer. Frame by frame
// the same as dsp::analyze_signal of read_audio's samples (the same windows, zero padding outside).
dsp::Features analyze_stream(MonoReader& reader, const dsp::AnalysisConfig& config) {
  dsp::LsfAnalyzer analyzer;
  analyzer.prepare(config);
  dsp::Features f;
  f.order = config.lpc_order;
  const int n_win = config.window_samples();
  const int64_t expect = config.n_frames(std::clamp<int64_t>(reader.info().source_frames, 0, int64_t{1} << 26));
  f.lsf_rad.reserve(static_cast<size_t>(expect * f.order));
  f.energy_db.reserve(static_cast<size_t>(expect));
  f.lpc_energy_db.reserve(static_cast<size_t>(expect));
  std::vector<float> pending, chunk, buf(static_cast<size_t>(n_win + 1));
  int64_t base = 0, total = 0, t = 0;  // pending[j] is sample base + j; total samples decoded
  auto analyze_frame = [&](int64_t frame) {
    const int64_t start = config.window_start(frame) - 1;  // one extra sample for pre-emphasis
    // Samples [start, start + n_win] from pending; zeros before the first and past the last.
    const int64_t lo = std::clamp<int64_t>(-start, 0, n_win + 1), hi = std::clamp<int64_t>(total - start, lo, n_win + 1);
    std::fill(buf.begin(), buf.begin() + lo, 0.0f);
    std::copy(pending.begin() + (start + lo - base), pending.begin() + (start + hi - base), buf.begin() + lo);
    std::fill(buf.begin() + hi, buf.end(), 0.0f);
    double lsf[dsp::kMaxLpcOrder], e, le;
    if (!analyzer.analyze(buf.data(), lsf, &e, &le)) ++f.n_fallback;
    f.lsf_rad.insert(f.lsf_rad.end(), lsf, lsf + f.order);
    f.energy_db.push_back(e);
    f.lpc_energy_db.push_back(le);
  };
  while (reader.read(chunk)) {
    pending.insert(pending.end(), chunk.begin(), chunk.end());
    total += static_cast<int64_t>(chunk.size());
    // Every frame whose window lies within the samples so far (its centre then does too).
    while (config.window_start(t) + n_win <= total) analyze_frame(t++);
    const int64_t keep_from = std::max<int64_t>(config.window_start(t) - 1, base);
    if (keep_from - base > 4 * MonoReader::kChunkFrames) {
      pending.erase(pending.begin(), pending.begin() + (keep_from - base));
      base = keep_from;
    }
  }
  for (const int64_t n = config.n_frames(total); t < n; ++t) analyze_frame(t);
  f.n_frames = t;
  return f;
}
}  // namespace

dsp::Features analyze_audio_file(const std::string& path, const dsp::AnalysisConfig& analysis, const Note& note) {
  AudioInfo info;
  dsp::Features f;
  {
    MonoReader reader(path);
    if (reader.info().source_rate_hz == analysis.sample_rate_hz) {
      f = analyze_stream(reader, analysis);
      info = reader.info();
    }
  }
  if (info.source_rate_hz == 0) f = dsp::analyze_signal(read_audio(path, analysis.sample_rate_hz, &info), analysis);
  if (note && info.n_nonfinite) note("warning: " + path + ": " + std::to_string(info.n_nonfinite) + " NaN/Inf samples replaced by 0");
  if (note && info.n_clipped > 100) note("warning: " + path + ": " + std::to_string(info.n_clipped) + " clipped samples");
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
  CorpusConfig cc;
  cc.analysis = model.analysis;
  return models::evaluate(
      model, rows.size(), [&](size_t i) { return load_utterance(rows[i], model.point_columns, cc, note); },
      [&](size_t i) { return rows[i].manifest + ":" + std::to_string(rows[i].line); }, config);
}

}  // namespace speechface::io
