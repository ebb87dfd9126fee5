// speechface models: evaluation as the paper does it (section 3): Pearson correlation between
// synthesized and true trajectories on speech-only frames. Speech frames: the frame log energy,
// median filtered over 112 ms ("in order not to disregard stop consonants"), above a threshold.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "controls.h"
#include "model.h"
#include "synth.h"
#include "trainer.h"
#include "trajectory.h"

namespace speechface::models {

struct SpeechMaskConfig {
  double median_ms = 112.0;
  // Threshold = the utterance's 95th-percentile (filtered) energy minus this many dB.
  double below_peak_db = 30.0;
  double frame_rate_hz = 60.0;
};

std::vector<uint8_t> speech_mask(const std::vector<double>& energy_db, const SpeechMaskConfig& config);

// Pearson r of x and y over frames with mask != 0; NaN when fewer than 3 frames or zero variance.
double pearson(const double* x, const double* y, int64_t n, int64_t stride_x, int64_t stride_y,
               const std::vector<uint8_t>& mask);

struct UtteranceScore {
  std::string utt;
  double whole = 0, lower = 0, upper = 0, aperture = 0;  // r (NaN when undefined)
  double jaw_open = 0, viseme_aa = 0;  // r of the jawOpen / aa controls with the true aperture
  int64_t n_speech_frames = 0;
};

// The paper's Table 2 for one utterance: r of synthesized against true points on speech frames
// (whole face = mean over coordinates; lower, upper lip; aperture upper - lower), plus the avatar
// controls jawOpen and aa against the true aperture.
struct Table2Config {
  SpeechMaskConfig mask;
  std::string lower_lip = "LL", upper_lip = "UL";
  std::string vertical_axis;           // "" = z when present, else y
  ControlsConfig controls;
  double speech_threshold_db = -45.0;  // the controls' speech gate (as live)
};
// Throws std::runtime_error when the model lacks the lip columns (naming them).
LipColumns table2_lips(const Model& model, const Table2Config& config);
UtteranceScore score_utterance(const Model& model, const ControlCalibration& calibration, const SynthResult& synth,
                               const FrameTrajectory& truth, const std::vector<double>& energy_db,
                               const Table2Config& config, const std::string& name);
UtteranceScore mean_score(const std::vector<UtteranceScore>& scores);  // NaNs skipped; frames summed

// A corpus scored as the paper's Table 2: each utterance synthesized (text-free, or with its labels)
// and scored, then the mean. The utterances come from load(i), i < n (io::evaluate reads them from
// manifests), one at a time, so a corpus need not fit in memory.
struct EvalConfig {
  SynthConfig synth;
  Table2Config table2;
  bool text = false;                 // use labels (text-assisted)
};
struct EvalReport {
  std::vector<UtteranceScore> utterances;
  UtteranceScore mean;               // mean over utterances (NaNs skipped)
  std::string lower_column, upper_column;
};
// load(i) throws what reading utterance i throws; `where(i)` names it in errors ("manifest:line").
EvalReport evaluate(const Model& model, size_t n, const std::function<TrainUtterance(size_t)>& load,
                    const std::function<std::string(size_t)>& where, const EvalConfig& config);

}  // namespace speechface::models
