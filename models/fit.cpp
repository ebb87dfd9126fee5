#include "fit.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "controls.h"
#include "dsp/smoother.h"
#include "eval.h"
#include "weighter/softmax.h"

namespace speechface::models {
namespace {

// Every query frame of every fold with its shortlist: what the weights' score needs, and nothing of
// the codebooks it came from.
struct Shortlists {
  int P = 0, S = 0;
  std::vector<float> h;       // frames x P: Eq. 5's h_k of the frame (without a_k)
  std::vector<float> h_mean;  // frames: the mean of those (the energy term's scale)
  std::vector<float> sd;      // frames x S x P: w_k - L_ck, signed (Eq. 7 needs the sign)
  std::vector<float> ed;      // frames x S: |e_t - e_c| (0 where the frame has no energy)
  std::vector<float> ap;      // frames x S: codeword c's lip aperture, mm
  struct Utterance {
    int64_t first = 0, n = 0;
    std::vector<double> truth;  // true aperture
    std::vector<uint8_t> mask;  // speech frames with a tracked trajectory
  };
  std::vector<Utterance> utts;
  double frame_rate_hz = 60.0;
};

// Runs f(i) for i in [0, n) on `threads` threads (each index once).
template <class F>
void parallel_for(int64_t n, int threads, F f) {
  std::atomic<int64_t> next{0};
  auto work = [&] {
    for (int64_t i; (i = next.fetch_add(1)) < n;) f(i);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

// One fold: speaker `held`'s utterances against `model` (trained without them).
void add_fold(const Model& model, const std::vector<const TrainUtterance*>& utts, const LipColumns& lips,
              const FitConfig& config, Shortlists& out) {
  const Codebook& cb = model.codebook;
  const int P = cb.lsf_order, S = out.S, nc = model.pca.n_components;
  const int64_t N = cb.n_codewords();
  std::vector<float> ap_cw(static_cast<size_t>(N));  // each codeword's aperture (upper - lower, mm)
  for (int64_t c = 0; c < N; ++c) {
    double v = model.pca.mean[lips.upper] - model.pca.mean[lips.lower];
    for (int j = 0; j < nc; ++j)
      v += cb.pcs[c * nc + j] * (model.pca.basis[lips.upper * nc + j] - model.pca.basis[lips.lower * nc + j]);
    ap_cw[c] = static_cast<float>(v);
  }
  const double beta0 = config.weighter.energy_weight;
  SpeechMaskConfig mask_cfg;
  mask_cfg.frame_rate_hz = model.analysis.frame_rate_hz;
  std::vector<int64_t> first(utts.size());
  int64_t total = static_cast<int64_t>(out.h_mean.size());
  for (size_t u = 0; u < utts.size(); ++u) {
    first[u] = total;
    total += std::min(utts[u]->features.n_frames, utts[u]->trajectory.n_frames);
  }
  out.h.resize(static_cast<size_t>(total * P));
  out.h_mean.resize(static_cast<size_t>(total));
  out.sd.resize(static_cast<size_t>(total * S * P));
  out.ed.resize(static_cast<size_t>(total * S));
  out.ap.resize(static_cast<size_t>(total * S));
  const size_t u0 = out.utts.size();
  out.utts.resize(u0 + utts.size());
  parallel_for(static_cast<int64_t>(utts.size()), config.threads, [&](int64_t u) {
    const TrainUtterance& tu = *utts[static_cast<size_t>(u)];
    const int64_t n = std::min(tu.features.n_frames, tu.trajectory.n_frames);
    auto& ou = out.utts[u0 + static_cast<size_t>(u)];
    ou.first = first[static_cast<size_t>(u)];
    ou.n = n;
    ou.mask = speech_mask(tu.features.energy_db, mask_cfg);
    ou.mask.resize(static_cast<size_t>(n), 0);
    ou.truth.assign(static_cast<size_t>(n), 0.0);
    const int D = tu.trajectory.dim;
    for (int64_t t = 0; t < n; ++t) {
      ou.mask[t] = ou.mask[t] && tu.trajectory.valid[t];
      ou.truth[t] = tu.trajectory.values[t * D + lips.upper] - tu.trajectory.values[t * D + lips.lower];
    }
    const double e_ref = loudest_db(tu.features.lpc_energy_db);
    std::vector<double> h(P), d(static_cast<size_t>(N));
    std::vector<int32_t> idx(static_cast<size_t>(N));
    for (int64_t t = 0; t < n; ++t) {
      const int64_t f = ou.first + t;
      const double* w = tu.features.lsf(t);
      dsp::lsf_weights(w, P, h.data());
      double h_mean = 0.0;
      for (int k = 0; k < P; ++k) h_mean += h[k] / P;
      const double e_t = energy_norm(tu.features.lpc_energy_db[t], e_ref);
      const bool energy = cb.has_energy() && std::isfinite(e_t);
      for (int64_t c = 0; c < N; ++c) {  // Eq. 5 with the starting weights (a = 1, beta0)
        const float* L = &cb.lsf_rad[c * P];
        double dc = energy ? beta0 * h_mean * std::fabs(e_t - cb.energy[c]) : 0.0;
        for (int k = 0; k < P; ++k) dc += h[k] * std::fabs(w[k] - L[k]);
        d[c] = dc;
      }
      std::iota(idx.begin(), idx.end(), 0);
      const int64_t s_n = std::min<int64_t>(S, N);
      std::nth_element(idx.begin(), idx.begin() + (s_n - 1), idx.end(), [&](int32_t a, int32_t b) {
        return d[a] != d[b] ? d[a] < d[b] : a < b;
      });
      for (int k = 0; k < P; ++k) out.h[f * P + k] = static_cast<float>(h[k]);
      out.h_mean[f] = static_cast<float>(h_mean);
      for (int j = 0; j < S; ++j) {
        const int32_t c = idx[static_cast<size_t>(std::min<int64_t>(j, s_n - 1))];  // (a codebook under S: repeats)
        for (int k = 0; k < P; ++k) out.sd[(f * S + j) * P + k] = static_cast<float>(w[k] - cb.lsf_rad[c * P + k]);
        out.ed[f * S + j] = energy ? static_cast<float>(std::fabs(e_t - cb.energy[c])) : 0.0f;
        out.ap[f * S + j] = ap_cw[c];
      }
    }
  });
}

// The mean per-utterance r of the smoothed retrieved aperture with weights a (P) and beta: the
// weighter's Eq. 5-8 on each frame's shortlist (the K nearest by the weighted distance, the gamma
// grid of Eq. 7), then the triangle, then Pearson on speech frames.
double score(const Shortlists& s, const std::vector<double>& a, double beta, const FitConfig& config) {
  const int P = s.P, S = s.S;
  const int K = config.weighter.max_candidates > 0 ? std::min(config.weighter.max_candidates, S) : S;
  const auto gammas = detail::gamma_grid(config.weighter);
  std::vector<double> r(s.utts.size());
  parallel_for(static_cast<int64_t>(s.utts.size()), config.threads, [&](int64_t u) {
    const auto& ou = s.utts[static_cast<size_t>(u)];
    std::vector<double> ap(static_cast<size_t>(ou.n)), hw(P), d(S), v(K), res(P);
    std::vector<int32_t> idx(S);
    for (int64_t t = 0; t < ou.n; ++t) {
      const int64_t f = ou.first + t;
      for (int k = 0; k < P; ++k) hw[k] = a[k] * s.h[f * P + k];
      const double eb = beta * s.h_mean[f];
      for (int j = 0; j < S; ++j) {
        const float* sd = &s.sd[(f * S + j) * P];
        double dj = eb * s.ed[f * S + j];
        for (int k = 0; k < P; ++k) dj += hw[k] * std::fabs(sd[k]);
        d[j] = dj;
      }
      std::iota(idx.begin(), idx.end(), 0);
      std::nth_element(idx.begin(), idx.begin() + (K - 1), idx.end(), [&](int32_t x, int32_t y) {
        return d[x] != d[y] ? d[x] < d[y] : x < y;
      });
      double d_min = d[idx[0]];
      for (int i = 1; i < K; ++i) d_min = std::min(d_min, d[idx[i]]);
      double best_err = std::numeric_limits<double>::infinity(), best_ap = 0.0;
      for (double g : gammas) {  // Eq. 6-7: the gamma whose reconstruction of w is nearest, by Eq. 5
        double z = 0.0, a_sum = 0.0;
        std::fill(res.begin(), res.end(), 0.0);
        for (int i = 0; i < K; ++i) {
          const int j = idx[i];
          v[i] = std::exp(-g * (d[j] - d_min));
          z += v[i];
          a_sum += v[i] * s.ap[f * S + j];
          const float* sd = &s.sd[(f * S + j) * P];
          for (int k = 0; k < P; ++k) res[k] += v[i] * sd[k];
        }
        double err = 0.0;
        for (int k = 0; k < P; ++k) err += hw[k] * std::fabs(res[k] / z);
        if (err < best_err) {
          best_err = err;
          best_ap = a_sum / z;  // Eq. 8, of the aperture (linear in the PCs)
        }
      }
      ap[static_cast<size_t>(t)] = best_ap;
    }
    dsp::smooth_triangular(ap, 1, config.triangle_ms, s.frame_rate_hz);
    r[static_cast<size_t>(u)] = pearson(ap.data(), ou.truth.data(), ou.n, 1, 1, ou.mask);
  });
  double sum = 0.0;
  int n = 0;
  for (double v : r)
    if (std::isfinite(v)) {
      sum += v;
      ++n;
    }
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

FitResult fit_eq5_weights(const std::vector<std::vector<const TrainUtterance*>>& speakers,
                          const std::vector<std::string>& columns, const dsp::AnalysisConfig& analysis,
                          const TrainConfig& train_config, const FitConfig& config, const Progress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (speakers.size() < 2)
    throw std::invalid_argument("fitting Eq. 5's weights needs two or more training speakers (one manifest each), got " +
                                std::to_string(speakers.size()));
  if (config.shortlist < 1 || !(config.step_down > 0 && config.step_down < 1) || !(config.step_up > 1) || config.rounds < 1)
    throw std::invalid_argument("fit: shortlist >= 1, 0 < step_down < 1 < step_up and rounds >= 1 are needed");
  const auto lips = lip_columns(columns);
  if (!lips.found()) throw std::invalid_argument("fitting Eq. 5's weights needs the lips' vertical coordinates (UL and LL) in the trajectories");
  Shortlists s;
  s.P = analysis.lpc_order;
  s.S = config.shortlist;
  s.frame_rate_hz = analysis.frame_rate_hz;
  for (size_t held = 0; held < speakers.size(); ++held) {
    if (speakers[held].empty()) throw std::invalid_argument("fit: training speaker " + std::to_string(held + 1) + " has no utterances");
    std::vector<TrainUtterance> others;
    for (size_t i = 0; i < speakers.size(); ++i)
      if (i != held)
        for (const auto* u : speakers[i]) others.push_back(*u);
    const Model fold = train(others, columns, analysis, train_config);
    add_fold(fold, speakers[held], lips, config, s);
    if (progress) progress("fit: speaker " + std::to_string(held + 1) + " of " + std::to_string(speakers.size()) +
                           " against the others' codebook (" + std::to_string(fold.codebook.n_codewords()) + " codewords)");
  }
  FitResult res;
  std::vector<double> x(static_cast<size_t>(s.P) + 1, 1.0);  // a_1..a_P, then beta
  x[s.P] = config.weighter.energy_weight > 0 ? config.weighter.energy_weight : 0.25;
  auto eval = [&](const std::vector<double>& p) {
    ++res.evaluations;
    return score(s, std::vector<double>(p.begin(), p.begin() + s.P), p[s.P], config);
  };
  double best = eval(x);
  res.r_before = best;
  for (int round = 0; round < config.rounds; ++round) {
    for (size_t j = 0; j < x.size(); ++j) {
      std::vector<double> keep = x;
      double keep_r = best;
      for (double step : {config.step_down, config.step_up}) {
        std::vector<double> y = x;
        y[j] = std::clamp(y[j] * step, 1e-3, j == static_cast<size_t>(s.P) ? 100.0 : 1000.0);
        const double r = eval(y);
        if (r > keep_r) {
          keep_r = r;
          keep = y;
        }
      }
      x = keep;
      best = keep_r;
    }
    if (progress) {
      char b[160];
      std::snprintf(b, sizeof b, "fit: round %d: inner cross-speaker aperture r %.4f (from %.4f), beta %.3f", round + 1, best,
                    res.r_before, x[s.P]);
      progress(b);
    }
  }
  for (int k = 0; k < s.P; ++k) x[k] = std::pow(x[k], config.shrink);
  res.r_after = config.shrink == 1.0 ? best : eval(x);
  res.lsf_weight.assign(x.begin(), x.begin() + s.P);
  res.energy_weight = x[s.P];
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace speechface::models
