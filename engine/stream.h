// speechface engine: one stream, the core every user drives (the C API's queued stream, a live
// session's analysis thread, serve's loops, the browser build). In the style of RNNoise's state or
// libopus' encoder: a plain object used from one thread at a time; no queue, thread, sink, callback
// or atomic of its own, and no allocation after construction.
//
//   push(samples) -> resample to 16 kHz (if needed) -> re-block to 60 Hz hops with the window's
//   look-ahead -> dsp::LsfAnalyzer -> models::Weighter over all 5L codewords (text-free, Eq. 5-8) ->
//   dsp::CausalTriangular -> Pca::reconstruct -> next() hands out the frame
//
// The contract is zlib's next_in: push() lends the stream the caller's samples and next() reads
// them in place, a block at a time, analysing one frame at a time; once next() returns nullptr they
// are all read and the caller may push again (or end_input()). Nothing inside can overflow, so
// nothing is dropped. The functions are those of offline `synth --smoother causal-triangular`: a
// file streamed through equals offline synthesis exactly, however its audio is cut into pushes.
// Two threads (an audio callback pushing, another analysing) put a queue in front: QueuedStream.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "dsp/analysis.h"
#include "dsp/smoother.h"
#include "frame.h"
#include "latency.h"
#include "models/controls.h"
#include "models/model.h"
#include "models/weighter.h"
#include "realtime.h"
#include "resampler.h"

namespace speechface::engine {

struct StreamConfig {
  models::WeighterConfig weighter;
  double triangle_ms = 100.0;          // causal triangle (delay = half of it, rounded to frames)
  // kCausalTriangular (offline's triangle, delayed) or kHeldTriangular (one frame sooner; the
  // low-latency preset's): the constructor refuses others.
  dsp::SmootherKind smoother = dsp::SmootherKind::kCausalTriangular;
  double speech_threshold_db = -45.0;  // speech flag: frame energy (dBFS) above this
  // >= 0: the budget's compute of a frame as an earlier stream of the same model and weigher measured
  // it (a server building hundreds of streams); < 0: the stream times five frames itself.
  double known_compute_s = -1.0;
  // Avatar controls (ARKit blendshapes, VRM visemes) per frame; controls.enabled = false leaves them out.
  models::ControlsConfig controls;
  // Calibration shared by many streams of one model (a server's, a C API model's); null: computed here.
  const models::ControlCalibration* calibration = nullptr;
  RtProbe rt_probe = nullptr;  // a test's allocation probe (queue.h); null in production
};

// The low-latency preset, resolved here for every entry point (`live`/`latency --low-latency`,
// serve's hello "low_latency", the C API's options.low_latency, the browser's { lowLatency: true }):
//   - the held triangle (one frame of smoother delay instead of two: 16.7 ms);
//   - the model's 20 ms twin where it has one (Model::low_latency_twin: the built-in's, or one a
//     caller attached; 5 ms); a model file keeps the window it was trained with;
//   - where the caller owns a device, a 64-frame buffer (kLowLatencyBlockFrames).
// Dev aperture r against the default: docs/ACCURACY.md section 6.
inline constexpr int kLowLatencyBlockFrames = 64;
struct StreamPreset {
  const models::Model* model;
  StreamConfig config;
};
// The model and config a stream of `model` gets: the preset applied when low_latency, else as given.
// The config's calibration, if set, must be the one of the model returned (twin_calibration: the
// twin's, used when the twin is chosen).
StreamPreset resolve_preset(const models::Model& model, StreamConfig config, bool low_latency,
                            const models::ControlCalibration* twin_calibration = nullptr);

struct StreamStats {
  uint64_t frames_out = 0;              // frames next() returned
  int64_t samples_in = 0;               // 16 kHz samples analysed
  uint64_t frames_analysed = 0;
  double compute_max_ms = 0, compute_mean_ms = 0;  // analysis per frame
};

// Lifetimes: the model must outlive the stream (its codebook is read in place), the samples of a
// push until next() returns nullptr.
class Stream {
 public:
  // input_rate_hz: the rate of the samples pushed (resampled to the model's rate inside). Allocates
  // everything the stream will need and times one frame (the budget's compute). Throws
  // std::invalid_argument naming a bad rate or a model too large for a frame.
  Stream(const models::Model& model, const StreamConfig& config, double input_rate_hz);
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;

  // Mono samples, any n, read in place by next(). capture_time_s: steady time at which the sample
  // `clock_frame` (input samples counted from the stream's first) arrived; -1: the last one pushed.
  // False (nothing taken) while an earlier push is not all read, or after end_input().
  bool push(const float* samples, size_t n, double capture_time_s, int64_t clock_frame = -1) noexcept;
  bool input_read() const { return in_n_ == 0; }  // the last push's samples are all read
  // End of input: after what was pushed, the rest is analysed with zero padding, as offline, and the
  // smoother flushed; the last frames then come out of next().
  void end_input() noexcept { input_done_ = true; }
  bool input_ended() const { return input_done_; }

  // The next frame, valid until the next call, or nullptr: none until more is pushed (or done()).
  const FaceFrame* next() {
    if (phase_ == Phase::kRunning && next_end_ > n_samples_ && in_n_ == 0 && !input_done_) return nullptr;  // inline: the common case
    return next_slow();
  }
  bool next(FaceFrame* out);  // the same into *out (true), without the arrays' unused tails
  bool done() const { return phase_ == Phase::kDone; }  // every frame returned
  // 16 kHz samples the next frame's window still lacks (0: it may be ready now, or the stream is
  // ending): a scheduler's hint for when to look again.
  int64_t samples_to_next_frame() const {
    return phase_ == Phase::kRunning && !pending_ && !input_done_ && in_n_ == 0 && next_end_ > n_samples_ ? next_end_ - n_samples_ : 0;
  }
  // The newest 16 kHz input samples [from, total) into out (at most max; those the ring still holds):
  // a recorder reads them after each push is read. Returns the count copied; total: samples_in.
  size_t copy_input_16k(int64_t from, float* out, size_t max) const;

  StreamStats stats() const;
  // The latency this stream adds by construction, plus the caller's device buffer.
  LatencyBudget latency_budget(double device_buffer_s = 0.0) const;
  double input_rate_hz() const { return input_rate_hz_; }
  int delay_frames() const { return smoother_.delay(); }
  const FrameLayout& layout() const { return layout_; }
  const models::ControlCalibration& calibration() const { return mapper_.calibration(); }
  // A weigher scratch shared by the streams one thread runs in turn (serve's loop: it stays in that
  // core's cache); null: the stream's own. False: it does not fit, the stream keeps its own.
  bool share_scratch(models::WeighterScratch* scratch) { return weighter_.share_scratch(scratch); }

 private:
  enum class Phase : uint8_t { kRunning, kFinalFrames, kFlushing, kDone };
  bool frame_ready() const;
  void take_block();
  void begin_final();
  void append_samples(const float* x, size_t n, double capture_time_s, int64_t clock_sample);
  void analyse_frame(int64_t m);
  double begin_frame(int64_t m);  // the window, LSFs, energy: the weigher's input
  void end_frame(int64_t m, double compute_s);  // the smoother, the pose, the counters
  void advance_frame();  // next_frame_ and what it needs
  const FaceFrame* next_slow();
  void emit_pose(const double* pcs, int64_t pose);
  double capture_time_of(int64_t sample) const;
  double measure_compute_s();
  const FaceFrame* hand_out();

  // What next() reads when it has nothing to do, first.
  int64_t n_samples_ = 0;              // 16 kHz samples received
  int64_t next_end_ = 0;               // samples the next frame needs (its window's end)
  const float* in_ = nullptr;          // the push being read
  size_t in_n_ = 0;
  Phase phase_ = Phase::kRunning;
  bool pending_ = false;               // a frame made, not yet handed out
  bool input_done_ = false;
  double in_capture_time_s_ = 0;       // the push's clock: the steady time of input sample in_clock_
  int64_t in_clock_ = 0;
  int64_t n_input_ = 0;                // input samples pushed

  const models::Model& model_;
  StreamConfig config_;
  dsp::AnalysisConfig ac_;
  double input_rate_hz_;
  std::unique_ptr<StreamResampler> resampler_;

  dsp::LsfAnalyzer analyzer_;
  models::Weighter weighter_;
  double energy_ref_db_ = 0.0;  // live E_ref of the energy term: max(P, loudest LPC frame so far), dB
  dsp::CausalTriangular smoother_;
  models::ControlMapper mapper_;
  FrameLayout layout_;
  std::vector<float> ring_;            // 16 kHz samples, power-of-two ring
  int64_t ring_mask_ = 0;
  int64_t next_frame_ = 0;             // next analysis frame m
  int64_t next_centre_ = 0;            // its centre sample (the offline frame count, at the end)
  int64_t flush_pose_ = 0;             // the next pose the smoother's flush gives
  std::vector<float> window_buf_;
  std::vector<double> lsf_, pcs_, smoothed_, energy_ring_;
  std::vector<double> clock_time_;     // per block: (16 kHz sample index, capture time) ring
  std::vector<int64_t> clock_sample_;
  size_t clock_pos_ = 0;
  double ratio_ = 1.0;                 // 16000 / input rate
  FaceFrame frame_;                    // the pose made, until next() hands it out
  int c_ll_ = -1, c_ul_ = -1;
  double compute_s_ = 0;               // one frame, timed at construction
  uint64_t frames_out_ = 0, frames_analysed_ = 0;
  double compute_max_s_ = 0, compute_sum_s_ = 0;
};

}  // namespace speechface::engine
