#include "analysis.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernels.h"
#include "simd.h"

namespace speechface::dsp {
namespace {

constexpr int kEnergyLanes = 8;        // the frame energy's interleaved partial sums
#ifdef SF_DSP_WIDE
const bool g_v4 = simd::x86_64_v4();
#endif
int g_lanes = 0;  // force_vector_lanes()

// The lags are what runs in parallel: kLags lags per pass, W to a vector in memory order (value q
// holds lags k0+Wq+W-1 .. k0+Wq, whose terms f[i-k0-Wq-W+1 .. i-k0-Wq] are adjacent). A multiply and an
// add per term, never fused, as in the scalar loop: the same bits at any width.
template <int W>
SF_DSP_INLINE inline void autocorrelation_impl(const double* f, int n, int order, double* r) noexcept {
  constexpr int kLags = 24;
  constexpr int kValues = kLags / W;
  using vd = typename DoubleLanes<W>::D;
  for (int k0 = 0; k0 <= order; k0 += kLags) {
    double acc[kLags] = {};
    // All kLags lags are summed (those past the order are dropped).
    const int i_all = std::min(k0 + kLags - 1, n);  // from here on every lag of the pass has a term
    for (int j = 0; j < kLags; ++j)
      for (int i = k0 + j; i < i_all; ++i) acc[j] += f[i] * f[i - k0 - j];
    vd q[kValues];
    for (int v = 0; v < kValues; ++v)
      for (int l = 0; l < W; ++l) q[v][l] = acc[W * v + W - 1 - l];
    for (int i = i_all; i < n; ++i) {
      const vd fi = vd{} + f[i];
      const double* back = f + i - k0;
      for (int v = 0; v < kValues; ++v) {  // unrolled: independent chains
        vd bv;
        std::memcpy(&bv, back - (W * v + W - 1), sizeof bv);
        q[v] += fi * bv;
      }
    }
    for (int v = 0; v < kValues; ++v)
      for (int l = 0; l < W; ++l) acc[W * v + l] = q[v][W - 1 - l];
    for (int j = 0; j < kLags && k0 + j <= order; ++j) r[k0 + j] = acc[j];
  }
}

// Four lanes built for AVX without FMA and plain x86-64 (where a value is two SSE registers); eight
// for x86-64-v4 with contraction off. Picked at load time.
#ifdef SF_DSP_WIDE
__attribute__((target_clones("avx", "default")))
#endif
void autocorrelation4(const double* f, int n, int order, double* r) noexcept { autocorrelation_impl<4>(f, n, order, r); }
#ifdef SF_DSP_WIDE
__attribute__((target("arch=x86-64-v4"), optimize("fp-contract=off")))
void autocorrelation8(const double* f, int n, int order, double* r) noexcept { autocorrelation_impl<8>(f, n, order, r); }
#endif

// Pre-emphasis, then the window, of samples[1..n] (samples[0]: the one before), into out; returns the
// energy of the windowed samples (before pre-emphasis) as kEnergyLanes interleaved sums (i mod
// kEnergyLanes: independent chains, vectorised) added pairwise at the end: the same bits at any width.
// Non-finite samples count as 0.
#ifdef SF_DSP_WIDE
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"), optimize("fp-contract=off")))
#endif
double window_frame(const float* samples, const double* win, double pre, int n, double* out) noexcept {
  auto sample = [samples](int i) -> double {
    const double v = samples[i];
    return std::isfinite(v) ? v : 0.0;
  };
  double part[kEnergyLanes] = {};
  for (int i0 = 0; i0 < n; i0 += kEnergyLanes) {
    const int m = std::min(kEnergyLanes, n - i0);
    for (int l = 0; l < m; ++l) {
      const int i = i0 + l;
      const double x = sample(i + 1), w = win[i];
      part[l] += (w * x) * (w * x);
      out[i] = w * (x - pre * sample(i));
    }
  }
  for (int width = kEnergyLanes / 2; width >= 1; width /= 2)
    for (int l = 0; l < width; ++l) part[l] += part[l + width];
  return part[0];
}

}  // namespace

bool wide_lanes() noexcept {
#ifdef SF_DSP_WIDE
  return g_v4 && g_lanes != 4;
#else
  return false;
#endif
}

void autocorrelation(const double* f, int n, int order, double* r) noexcept {
#ifdef SF_DSP_WIDE
  if (wide_lanes()) return autocorrelation8(f, n, order, r);
#endif
  autocorrelation4(f, n, order, r);
}

int vector_lanes() noexcept { return wide_lanes() ? 8 : 4; }

void force_vector_lanes(int lanes) noexcept { g_lanes = lanes; }


int AnalysisConfig::window_samples() const {
  return static_cast<int>(std::lround(window_ms * sample_rate_hz / 1000.0));
}

int64_t AnalysisConfig::frame_centre(int64_t n) const {
  return static_cast<int64_t>(std::llround(static_cast<double>(n) * sample_rate_hz / frame_rate_hz));
}

int64_t AnalysisConfig::n_frames(int64_t n_samples) const {
  if (n_samples <= 0) return 0;
  // Largest n with frame_centre(n) <= n_samples - 1, plus one.
  int64_t n = static_cast<int64_t>(std::floor((n_samples - 1) * frame_rate_hz / sample_rate_hz)) + 1;
  while (n > 0 && frame_centre(n - 1) > n_samples - 1) --n;
  while (frame_centre(n) <= n_samples - 1) ++n;
  return n;
}

double levinson_durbin(const double* r, int order, double* a) noexcept {
  // Levinson-Durbin, Makhoul 1975 eq. 38: a_i^(i) = k_i, a_j^(i) = a_j^(i-1) + k_i a_{i-j}^(i-1).
  a[0] = 1.0;
  for (int j = 1; j <= order; ++j) a[j] = 0.0;
  double err = r[0];
  if (!(err > 0.0)) return 0.0;
  for (int i = 1; i <= order; ++i) {
    // sum_{j<i} a_j r_{i-j} as four interleaved partial sums (j mod 4): independent chains.
    double part[4] = {0.0, 0.0, 0.0, 0.0};
    for (int j = 1; j < i; ++j) part[j & 3] += a[j] * r[i - j];
    const double acc = r[i] + ((part[0] + part[1]) + (part[2] + part[3]));
    const double k = -acc / err;
    if (!(std::fabs(k) < 1.0)) break;  // keep the stable order-(i-1) filter
    for (int j = 1, l = i - 1; j <= l; ++j, --l) {  // a_j and a_{i-j} from the old pair
      const double aj = a[j], al = a[l];
      a[j] = aj + k * al;
      a[l] = al + k * aj;  // j == l: the same value twice
    }
    a[i] = k;
    err *= (1.0 - k * k);
  }
  return err;
}

void lsf_weights(const double* lsf_rad, int order, double* h) noexcept {
  // Eq. 5 (Arslan & Talkin; Laroia et al. 1991): closely spaced LSFs (formant peaks) weigh more.
  for (int k = 0; k < order; ++k) {
    const double left = k == 0 ? lsf_rad[0] : lsf_rad[k] - lsf_rad[k - 1];
    const double right = k == order - 1 ? kPi - lsf_rad[k] : lsf_rad[k + 1] - lsf_rad[k];
    h[k] = 1.0 / std::max(std::min(std::fabs(left), std::fabs(right)), 1e-6);
  }
}

void enforce_lsf_order(double* lsf_rad, int order, double min_gap_rad) noexcept {
  for (int k = 0; k < order; ++k) {
    if (!std::isfinite(lsf_rad[k])) lsf_rad[k] = kPi * (k + 1) / (order + 1);
  }
  if (!std::is_sorted(lsf_rad, lsf_rad + order)) std::sort(lsf_rad, lsf_rad + order);
  double lo = min_gap_rad;
  for (int k = 0; k < order; ++k) {
    lsf_rad[k] = std::max(lsf_rad[k], lo);
    lo = lsf_rad[k] + min_gap_rad;
  }
  double hi = kPi - min_gap_rad;
  for (int k = order - 1; k >= 0; --k) {
    lsf_rad[k] = std::min(lsf_rad[k], hi);
    hi = lsf_rad[k] - min_gap_rad;
  }
}

void LsfAnalyzer::prepare(const AnalysisConfig& config) {
  if (config.lpc_order < 1 || config.lpc_order > kMaxLpcOrder)
    throw std::invalid_argument("lpc order must be in 1.." + std::to_string(kMaxLpcOrder) + ", got " +
                                std::to_string(config.lpc_order));
  if (config.sample_rate_hz <= 0 || !(config.frame_rate_hz > 0.0) || config.window_samples() < 2 * config.lpc_order)
    throw std::invalid_argument("analysis window of " + std::to_string(config.window_ms) +
                                " ms is too short for lpc order " + std::to_string(config.lpc_order));
  if (config.min_lsf_gap_rad * (config.lpc_order + 1) >= kPi)
    throw std::invalid_argument("min LSF gap too large for the lpc order");
  config_ = config;
  const int n = config.window_samples();
  window_.resize(n);
  for (int i = 0; i < n; ++i) window_[i] = 0.54 - 0.46 * std::cos(2.0 * kPi * i / (n - 1));  // Hamming
  lag_window_.resize(config.lpc_order + 1);
  for (int k = 0; k <= config.lpc_order; ++k) {
    const double x = 2.0 * kPi * config.lag_window_hz * k / config.sample_rate_hz;
    lag_window_[k] = std::exp(-0.5 * x * x);  // Gaussian lag window
  }
  lag_window_[0] = 1.0 + std::pow(10.0, config.white_noise_db / 10.0);  // white-noise correction
  window_power_ = 0.0;
  for (int i = 0; i < n; ++i) window_power_ += window_[i] * window_[i];
  seed_ = LsfSeed{};
  frame_.resize(n);
  r_.resize(config.lpc_order + 1);
  a_.resize(config.lpc_order + 1);
}

bool LsfAnalyzer::analyze(const float* samples, double* lsf_rad, double* energy_db, double* lpc_energy_db) noexcept {
  const int n = static_cast<int>(window_.size());
  const int order = config_.lpc_order;
  const double energy = window_frame(samples, window_.data(), config_.preemphasis, n, frame_.data());
  *energy_db = 10.0 * std::log10(energy / window_power_ + 1e-12);  // >= -120 dB, finite
  double r_raw[kMaxLpcOrder + 1];
  autocorrelation(frame_.data(), n, order, r_raw);
  for (int k = 0; k <= order; ++k) r_[k] = r_raw[k] * lag_window_[k];
  if (lpc_energy_db) *lpc_energy_db = 10.0 * std::log10(r_raw[0] / n + 1e-10);  // >= -100 dB, finite
  bool ok = false;
  if (r_[0] > 1e-14 * n) {  // below this the frame is digital silence: LPC is undefined
    levinson_durbin(r_.data(), order, a_.data());
    ok = lpc_to_lsf(a_.data(), order, lsf_rad, &seed_);
  } else {
    flat_lsf(order, lsf_rad);
  }
  enforce_lsf_order(lsf_rad, order, config_.min_lsf_gap_rad);
  return ok;
}

Features analyze_signal(const std::vector<float>& samples, const AnalysisConfig& config) {
  LsfAnalyzer analyzer;
  analyzer.prepare(config);
  Features f;
  f.order = config.lpc_order;
  f.n_frames = config.n_frames(static_cast<int64_t>(samples.size()));
  f.lsf_rad.resize(static_cast<size_t>(f.n_frames * f.order));
  f.energy_db.resize(static_cast<size_t>(f.n_frames));
  f.lpc_energy_db.resize(static_cast<size_t>(f.n_frames));
  const int n_win = config.window_samples();
  std::vector<float> buf(static_cast<size_t>(n_win + 1));
  const int64_t n_samples = static_cast<int64_t>(samples.size());
  for (int64_t t = 0; t < f.n_frames; ++t) {
    const int64_t start = config.window_start(t) - 1;  // one extra sample for pre-emphasis
    for (int i = 0; i <= n_win; ++i) {
      const int64_t s = start + i;
      buf[i] = (s >= 0 && s < n_samples) ? samples[s] : 0.0f;
    }
    if (!analyzer.analyze(buf.data(), f.lsf_rad.data() + t * f.order, &f.energy_db[t], &f.lpc_energy_db[t])) ++f.n_fallback;
  }
  return f;
}

}  // namespace speechface::dsp

