// speechface io: corpora on disk -> training/evaluation utterances (files + dsp + models glue).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "dsp/analysis.h"
#include "files.h"
#include "models/controls.h"
#include "models/eval.h"
#include "models/synth.h"
#include "models/trainer.h"

namespace speechface::io {

struct CorpusConfig {
  dsp::AnalysisConfig analysis;
  models::ResampleConfig resample;
  // Audio and trajectory may differ in length by up to this much: frames past the trajectory's end
  // are masked, a longer trajectory is cut. A larger mismatch is an error naming both files.
  double max_length_mismatch_s = 0.5;
};

using Note = std::function<void(const std::string&)>;

// One utterance: audio -> features, trajectory -> 60 Hz frames with `columns` (names; missing one is
// an error naming the file), labels (checked against the audio's duration).
models::TrainUtterance load_utterance(const ManifestRow& row, const std::vector<std::string>& columns,
                                      const CorpusConfig& config, const Note& note = {});

// Point columns common to every trajectory of the manifests, in the first one's order; columns not
// in all of them are dropped with a note naming them.
std::vector<std::string> common_columns(const std::vector<ManifestRow>& rows, const Note& note = {});

std::vector<ManifestRow> read_manifests(const std::vector<std::string>& paths);

// Audio file -> 16 kHz features with the model's analysis (warnings through note).
dsp::Features analyze_audio_file(const std::string& path, const dsp::AnalysisConfig& analysis, const Note& note = {});

// Labels checked against the utterance's duration (labels ending past it by > 0.5 s: error).
models::Labels load_labels_checked(const std::string& path, double audio_duration_s);

// models::evaluate (the scoring lives there) over a manifest's utterances, read one at a time.
using EvalConfig = models::EvalConfig;
using EvalReport = models::EvalReport;
EvalReport evaluate(const models::Model& model, const std::vector<ManifestRow>& rows, const EvalConfig& config,
                    const Note& note = {});

}  // namespace speechface::io
