// speechface dsp: per-frame speech analysis (pre-emphasis, Hamming window, autocorrelation,
// Levinson-Durbin, LPC -> line spectral frequencies, Eq. 5 weights, log energy).
//
// Design goals: one LSF vector per 60 Hz output frame; frame n is centred at sample
// round(n * fs / frame_rate). All per-stream state is sized in prepare(); analyze() is
// real-time safe (noexcept, no allocation, no locks, no I/O) and never returns NaN: degenerate
// frames (silence, DC, a pure tone, clipping) fall back to finite, ordered LSFs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace speechface::dsp {

inline constexpr int kAnalysisRateHz = 16000;  // every signal is resampled to this rate
inline constexpr int kMaxLpcOrder = 32;

struct AnalysisConfig {
  int sample_rate_hz = kAnalysisRateHz;
  double frame_rate_hz = 60.0;        // output frames per second (the paper's 60 Hz)
  int lpc_order = 20;                 // P of Eq. 5 (order 20 + 30 ms: +0.02 r on STEM-E2VA: ../shared/design/FINDINGS.md)
  double window_ms = 30.0;            // Hamming window length
  double preemphasis = 0.97;          // x[n] - a x[n-1]
  double lag_window_hz = 60.0;        // Gaussian lag window bandwidth (0 = off): tames sharp peaks
  double white_noise_db = -40.0;      // r[0] *= 1 + 10^(dB/10): noise floor that keeps Levinson stable
  double min_lsf_gap_rad = 0.005;     // LSFs are pushed apart at least this much (bounds h_k of Eq. 5)

  int window_samples() const;         // round(window_ms * fs / 1000)
  // Centre sample of output frame n: round(n * fs / frame_rate).
  int64_t frame_centre(int64_t n) const;
  // First sample of frame n's window (may be negative: zero padding before the signal).
  int64_t window_start(int64_t n) const { return frame_centre(n) - window_samples() / 2; }
  // Number of output frames for a signal of n_samples: frames whose centre lies inside it.
  int64_t n_frames(int64_t n_samples) const;
};

// Autocorrelation r[k] = sum_{i=k}^{n-1} f[i] f[i-k] for k = 0..order (order <= kMaxLpcOrder, n >= 1),
// each lag summed over i ascending: bit for bit the plain double loop (tested). Real-time safe.
void autocorrelation(const double* f, int n, int order, double* r) noexcept;

// The doubles per vector of the autocorrelation and the LSF root refinement: 8 on a CPU with
// AVX-512 (x86-64-v4), else 4. Every width gives the same bits (tested). force_vector_lanes(4) makes
// the AVX-512 CPU use 4, 0 undoes it: for tests and benchmarks, before any analysis thread starts.
int vector_lanes() noexcept;
void force_vector_lanes(int lanes) noexcept;

// Levinson-Durbin recursion (Makhoul 1975, eq. 38). in: r[0..order]; out: a[0..order], a[0] = 1,
// A(z) = sum a_k z^-k. Returns the prediction error power (>= 0). Iteration-safe: a reflection
// coefficient with |k| >= 1 stops the recursion and keeps the stable lower-order filter.
double levinson_durbin(const double* r, int order, double* a) noexcept;

// A stream's previous roots of the P and Q series (x = cos omega, descending), which seed the next
// frame's root search, and how many frames each search found.
struct LsfSeed {
  bool valid = false;
  int n_p = 0, n_q = 0;
  double x_p[kMaxLpcOrder / 2 + 2] = {}, x_q[kMaxLpcOrder / 2 + 2] = {};
  int64_t seeded = 0, searched = 0;  // frames whose roots the seeds bracketed; frames searched on the grid
};

// LPC -> LSF (Kabal & Ramachandran 1986: Chebyshev series of P and Q; coarse grid search, the fine
// grid when a cell hides two roots, Illinois refinement of each bracket). With a seed: first one
// bracket per previous root (all roots are then provably found, and the same to 1e-14 as on the
// grid), the grid when a bracket misses; the seed is updated.
// in: a[0..order] with a[0] = 1; out: lsf[0..order-1] in radians, ascending in (0, pi).
// Returns false (and writes the flat-spectrum LSFs k*pi/(order+1)) when not all roots were found.
bool lpc_to_lsf(const double* a, int order, double* lsf_rad, LsfSeed* seed = nullptr) noexcept;

// Eq. 5 weights h_k = 1 / min(|w_k - w_{k-1}|, |w_k - w_{k+1}|), w_0 = 0, w_{P+1} = pi.
// in: lsf[0..order-1] (ascending); out: h[0..order-1].
void lsf_weights(const double* lsf_rad, int order, double* h) noexcept;

// Enforce ascending LSFs in (0, pi) at least min_gap apart (deterministic, idempotent on good input).
void enforce_lsf_order(double* lsf_rad, int order, double min_gap_rad) noexcept;

// Per-stream analyzer with all buffers sized in prepare().
class LsfAnalyzer {
 public:
  void prepare(const AnalysisConfig& config);
  const AnalysisConfig& config() const { return config_; }
  const LsfSeed& seed() const { return seed_; }  // how many frames the seeded root search found
  // Real-time safe. in: window_samples()+1 samples starting one sample before the window (the extra
  // sample feeds pre-emphasis); out: lsf[0..order-1] (rad), energy (dB re full scale, Hamming window)
  // and, if non-null, the energy of the LPC frame itself (pre-emphasised and windowed):
  // 10 log10(sum s^2 / n + 1e-10), the E_t of the Eq. 5 energy term.
  // Non-finite input samples are treated as 0. Returns false if the fallback LSFs were used.
  bool analyze(const float* samples, double* lsf_rad, double* energy_db, double* lpc_energy_db = nullptr) noexcept;

 private:
  AnalysisConfig config_;
  std::vector<double> window_;      // Hamming
  std::vector<double> lag_window_;  // [0..order]
  std::vector<double> frame_;       // pre-emphasised, windowed
  std::vector<double> r_, a_;
  double window_power_ = 0.0;  // sum of the window's squares
  LsfSeed seed_;               // the previous frame's roots
};

// Offline: one LSF vector per output frame of a 16 kHz signal (zero padding outside it).
struct Features {
  int order = 0;
  int64_t n_frames = 0;
  std::vector<double> lsf_rad;    // n_frames x order, row-major
  std::vector<double> energy_db;  // n_frames
  std::vector<double> lpc_energy_db;  // n_frames: the LPC frame's energy (pre-emphasised, windowed)
  int64_t n_fallback = 0;         // frames that used the flat-spectrum fallback
  const double* lsf(int64_t frame) const { return lsf_rad.data() + frame * order; }
};
Features analyze_signal(const std::vector<float>& samples_16k, const AnalysisConfig& config);

}  // namespace speechface::dsp
