// speechface models: synthesis of PC and face point trajectories from speech (section 2.3).
#pragma once

#include <cstdint>
#include <vector>

#include "dsp/analysis.h"
#include "dsp/smoother.h"
#include "model.h"
#include "trainer.h"
#include "weighter.h"

namespace speechface::models {

struct SynthConfig {
  dsp::SmootherKind smoother = dsp::SmootherKind::kTriangular;
  double triangle_ms = 100.0;     // "a triangular averaging window over a 100 ms duration"
  double spline_knot_ms = 100.0;  // knot spacing of the least-squares cubic B-spline
  int top_n = 3;                  // text-assisted: top-N context-phones (paper: 3)
  double xi = 12.0;               // Eq. 4, > 10 so the centre phone dominates
  WeighterConfig weighter;
  // E_ref of the energy term: the utterance's loudest frame (offline), or as live: max(P, the
  // loudest frame so far), with which synth equals `live --input` (tested).
  enum class EnergyRef { kUtterance, kLive } energy_ref = EnergyRef::kUtterance;
};

struct SynthResult {
  int64_t n_frames = 0;
  int n_pcs = 0, n_dims = 0;
  std::vector<double> pcs;     // n_frames x n_pcs, smoothed; row n = pose at n / frame_rate
  std::vector<double> points;  // n_frames x n_dims
  std::vector<double> gamma;   // chosen gamma per frame (Eq. 7)
  int delay_frames = 0;        // causal smoother's delay (compensated in the rows' times)
};

// Eq. 4 similarity of a test context-phone (phone ids of the model, kNoPhone at edges or unknown
// phones) to every codebook context-phone; returns the codeword indices of the top_n context-phones.
std::vector<int32_t> context_codewords(const Model& model, const ContextPhone& test, int top_n, double xi);

// Test context-phone of each frame from labels (unknown phones map to kNoPhone).
std::vector<ContextPhone> frame_contexts(const Model& model, const Labels& labels, int64_t n_frames);

// labels == nullptr: text-free search over all 5L codewords.
SynthResult synthesize(const Model& model, const dsp::Features& features, const Labels* labels,
                       const SynthConfig& config);

}  // namespace speechface::models
