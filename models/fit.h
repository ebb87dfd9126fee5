// speechface models: Eq. 5's per-LSF weights a_k and beta, fitted across training speakers (beyond
// the paper). Every user of a pooled model is an unseen speaker; weights that make one speaker's
// frames find the other speakers' codewords better carry over to a new voice.
//
// Leave one training speaker out, inside the training set: each speaker's frames are queried against
// a codebook trained on the others, and the fit maximises the mean per-utterance r of the smoothed
// retrieved lip aperture against the speaker's own (speech frames, Table 2's mask). The search is
// by coordinates in log steps (each weight x0.6 or x1.6, kept when r rises), two rounds. Each
// frame's candidates are its nearest under the starting weights (the shortlist), re-ranked exactly
// there: the top K by the weighted Eq. 5, then Eq. 6-7's gamma grid, as the weighter does.
#pragma once

#include <string>
#include <vector>

#include "trainer.h"
#include "weighter.h"

namespace speechface::models {

struct FitConfig {
  double shrink = 1.0;     // the fitted a_k ^ shrink (0.5: halfway to 1 in log terms); beta as fitted
  int rounds = 2;          // passes over the 21 coordinates
  int shortlist = 120;     // candidates per frame, the nearest under the starting weights
  double step_down = 0.6, step_up = 1.6;
  double triangle_ms = 100.0;  // the smoother the aperture is scored through (as synthesis)
  WeighterConfig weighter;     // K (max_candidates), the gamma grid, the starting beta (energy_weight)
  int threads = 2;
};

struct FitResult {
  std::vector<float> lsf_weight;  // a_k, one per LSF
  double energy_weight = 0.0;     // beta
  double r_before = 0.0, r_after = 0.0;  // the inner cross-speaker mean aperture r, a = 1 and fitted
  int evaluations = 0;
  double seconds = 0.0;
};

// speakers: each speaker's training utterances (two or more speakers; trajectories in `columns`
// order, which must name the lips' vertical coordinates). Trains one codebook per speaker left out
// (train_config, quietly). Throws std::invalid_argument naming what is missing.
FitResult fit_eq5_weights(const std::vector<std::vector<const TrainUtterance*>>& speakers,
                          const std::vector<std::string>& columns, const dsp::AnalysisConfig& analysis,
                          const TrainConfig& train_config, const FitConfig& config, const Progress& progress = {});

}  // namespace speechface::models
