#include "synth.h"

#include <algorithm>
#include <limits>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

namespace speechface::models {

std::vector<int32_t> context_codewords(const Model& model, const ContextPhone& test, int top_n, double xi) {
  const int K = static_cast<int>(model.phones.size());
  auto S = [&](int32_t a, int32_t b) -> double {
    if (a == kNoPhone || b == kNoPhone) return a == b ? 1.0 : 0.0;  // both at an utterance edge
    return model.similarity[static_cast<size_t>(a) * K + b];
  };
  const int64_t L = static_cast<int64_t>(model.contexts.size());
  std::vector<double> score(L);
  for (int64_t j = 0; j < L; ++j) {
    const ContextPhone& c = model.contexts[j];
    double n = S(test[kContext], c[kContext]);  // Eq. 4: S_cj + sum_i xi^-i (S_lij + S_rij)
    double w = 1.0;
    for (int i = 1; i <= kContext; ++i) {
      w /= xi;
      n += w * (S(test[kContext - i], c[kContext - i]) + S(test[kContext + i], c[kContext + i]));
    }
    score[j] = n;
  }
  std::vector<int64_t> idx(L);
  std::iota(idx.begin(), idx.end(), 0);
  const int64_t n_top = std::min<int64_t>(top_n, L);
  std::partial_sort(idx.begin(), idx.begin() + n_top, idx.end(),
                    [&](int64_t a, int64_t b) { return score[a] > score[b] || (score[a] == score[b] && a < b); });
  std::vector<char> chosen(L, 0);
  for (int64_t i = 0; i < n_top; ++i) chosen[idx[i]] = 1;
  std::vector<int32_t> cw;
  for (int64_t i = 0; i < model.codebook.n_codewords(); ++i)
    if (chosen[model.codebook.segment_of[i]]) cw.push_back(static_cast<int32_t>(i));
  return cw;
}

std::vector<ContextPhone> frame_contexts(const Model& model, const Labels& labels, int64_t n_frames) {
  std::map<std::string, int32_t> id;
  for (size_t k = 0; k < model.phones.size(); ++k) id[model.phones[k]] = static_cast<int32_t>(k);
  const int n_lab = static_cast<int>(labels.phone.size());
  std::vector<int32_t> lab_id(n_lab);
  for (int j = 0; j < n_lab; ++j) {
    auto it = id.find(canonical_phone(labels.phone[j]));
    lab_id[j] = it == id.end() ? kNoPhone : it->second;
  }
  std::vector<ContextPhone> out(static_cast<size_t>(n_frames));
  const double fr = model.analysis.frame_rate_hz;
  int j = 0;
  for (int64_t t = 0; t < n_frames; ++t) {
    const double time = t / fr;
    while (j + 1 < n_lab && labels.end_s[j] <= time) ++j;
    for (int o = -kContext; o <= kContext; ++o) {
      const int q = j + o;
      out[t][o + kContext] = (q >= 0 && q < n_lab) ? lab_id[q] : kNoPhone;
    }
  }
  return out;
}

SynthResult synthesize(const Model& model, const dsp::Features& features, const Labels* labels,
                       const SynthConfig& config) {
  if (features.order != model.analysis.lpc_order)
    throw std::invalid_argument("features have lpc order " + std::to_string(features.order) + ", model expects " +
                                std::to_string(model.analysis.lpc_order));
  const bool text = labels && !labels->empty();
  if (text && !model.has_labels())
    throw std::invalid_argument("--labels given but the model was trained without labels (text-free only)");
  SynthResult r;
  r.n_frames = features.n_frames;
  r.n_pcs = model.pca.n_components;
  r.n_dims = model.pca.n_dims;
  r.pcs.assign(static_cast<size_t>(r.n_frames * r.n_pcs), 0.0);
  r.gamma.assign(static_cast<size_t>(r.n_frames), 0.0);
  Weighter weighter;
  weighter.prepare(model.codebook, config.weighter);

  std::vector<ContextPhone> ctx;
  if (text) ctx = frame_contexts(model, *labels, r.n_frames);
  std::vector<int32_t> subset;
  ContextPhone last{};
  bool have_last = false;
  // The energy term's e_t (NaN: none, for features without LPC energies or models without the term).
  const bool energy = weighter.uses_energy() && static_cast<int64_t>(features.lpc_energy_db.size()) == r.n_frames;
  double e_ref = config.energy_ref == SynthConfig::EnergyRef::kLive ? model.energy_ref_db : loudest_db(features.lpc_energy_db);
  for (int64_t t = 0; t < r.n_frames; ++t) {
    double* out = &r.pcs[t * r.n_pcs];
    double e_t = std::numeric_limits<double>::quiet_NaN();
    if (energy) {
      if (config.energy_ref == SynthConfig::EnergyRef::kLive) e_ref = std::max(e_ref, features.lpc_energy_db[t]);
      e_t = energy_norm(features.lpc_energy_db[t], e_ref);
    }
    WeighterResult wr;
    if (text) {
      if (!have_last || ctx[t] != last) {  // Eq. 4 ranking once per label
        subset = context_codewords(model, ctx[t], config.top_n, config.xi);
        last = ctx[t];
        have_last = true;
      }
      wr = weighter.process(features.lsf(t), e_t, subset.data(), static_cast<int64_t>(subset.size()), out);
    } else {
      wr = weighter.process(features.lsf(t), e_t, nullptr, 0, out);
    }
    r.gamma[t] = wr.gamma;
  }

  switch (config.smoother) {
    case dsp::SmootherKind::kNone: break;
    case dsp::SmootherKind::kTriangular:
      dsp::smooth_triangular(r.pcs, r.n_pcs, config.triangle_ms, model.analysis.frame_rate_hz);
      break;
    case dsp::SmootherKind::kSpline:
      dsp::smooth_spline(r.pcs, r.n_pcs, config.spline_knot_ms, model.analysis.frame_rate_hz);
      break;
    case dsp::SmootherKind::kCausalTriangular:
    case dsp::SmootherKind::kHeldTriangular: {
      // The streaming smoother the live engine uses; its delay is compensated by row position.
      dsp::CausalTriangular causal;
      causal.prepare(r.n_pcs, config.triangle_ms, model.analysis.frame_rate_hz,
                     config.smoother == dsp::SmootherKind::kHeldTriangular);
      r.delay_frames = causal.delay();
      std::vector<double> out(r.pcs.size());
      int64_t pose = 0;
      for (int64_t t = 0; t < r.n_frames; ++t)
        if (causal.push(&r.pcs[t * r.n_pcs], &out[pose * r.n_pcs])) ++pose;
      while (pose < r.n_frames && causal.flush(&out[pose * r.n_pcs])) ++pose;
      r.pcs.swap(out);
      break;
    }
  }
  r.points.resize(static_cast<size_t>(r.n_frames * r.n_dims));
  for (int64_t t = 0; t < r.n_frames; ++t) model.pca.reconstruct(&r.pcs[t * r.n_pcs], &r.points[t * r.n_dims]);
  return r;
}

}  // namespace speechface::models
