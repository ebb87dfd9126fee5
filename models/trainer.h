// speechface models: offline training (the paper's section 2.1-2.2).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "dsp/analysis.h"
#include "labels.h"
#include "model.h"
#include "trajectory.h"

namespace speechface::models {

struct TrainUtterance {
  std::string name;
  dsp::Features features;       // one LSF vector per frame
  FrameTrajectory trajectory;   // same frame count, columns in Model::point_columns order
  Labels labels;                // may be empty
};

struct TrainConfig {
  double pca_variance = 0.99;  // keep components for this fraction of variance ...
  int max_components = 0;      // ... capped at this many (0 = no cap)
  std::string normalisation = "utterance";  // "utterance": each utterance's mean pose removed; "none"
  int auto_segment_frames = 5; // automatic segmentation when there are no labels: fixed 5-frame segments
  double nu = 10.0;            // Eq. 3
  bool energy = true;          // store each codeword's e_c for Eq. 5's energy term (beyond the paper)
};

using Progress = std::function<void(const std::string&)>;

// Throws std::invalid_argument naming the problem (empty corpus, no valid frames, ...).
Model train(const std::vector<TrainUtterance>& corpus, const std::vector<std::string>& point_columns,
            const dsp::AnalysisConfig& analysis, const TrainConfig& config, const Progress& progress = {});

// Top-3 table of the paper's Table 1: for each phone, the most similar other phones.
struct SimilarityRow {
  std::string phone;
  std::vector<std::pair<std::string, double>> closest;
};
std::vector<SimilarityRow> similarity_table(const Model& model, int n_closest = 3);

}  // namespace speechface::models
