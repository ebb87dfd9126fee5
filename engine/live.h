// speechface engine: the live pipeline (the product's heart).
//
//   source (audio callback | file thread) --BlockQueue (lock-free)--> analysis thread:
//     resample to 16 kHz (if needed) -> re-block to 60 Hz hops with the window's look-ahead ->
//     dsp::LsfAnalyzer -> models::Weighter over all 5L codewords (text-free, Eq. 5-8) ->
//     dsp::CausalTriangular -> Pca::reconstruct
//   --frame queue (lock-free)--> sink thread -> FrameSink
//
// The analysis thread uses the same functions as offline `synth --smoother causal-triangular`, so a
// file run equals offline synthesis exactly. Per-frame work is real-time safe (buffers sized in
// the constructor); the sink thread may block without stalling analysis: frames it cannot take
// are dropped and counted. Idle threads do not spin: the analysis thread sleeps until the callback
// that completes the next frame is due (from the callbacks' arrival times; 0.5 ms polls after
// that, and always for a source faster than real time), the sink thread waits on a semaphore the
// analysis thread posts per frame. The audio callback itself never signals anyone.
#pragma once

#include <atomic>
#include <concurrentqueue/concurrentqueue.h>
#include <concurrentqueue/lightweightsemaphore.h>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "dsp/analysis.h"
#include "dsp/smoother.h"
#include "frame.h"
#include "queue.h"
#include "resampler.h"
#include "models/controls.h"
#include "models/model.h"
#include "models/weighter.h"

namespace speechface::engine {

struct LiveConfig {
  models::WeighterConfig weighter;
  double triangle_ms = 100.0;         // causal triangle (delay = half of it, rounded to frames)
  size_t audio_queue_blocks = 512;    // ~8 s of 256-frame blocks at 16 kHz
  size_t frame_queue_frames = 512;    // ~8.5 s of 60 Hz frames (none with external_threads)
  double speech_threshold_db = -45.0; // speech flag: frame energy (dBFS) above this
  double record_max_s = 0.0;          // > 0: keep up to this much 16 kHz input (see recorded())
  std::string lower_lip = "LL", upper_lip = "UL";
  // Lossless (file input as fast as possible): analysis waits for room in the frame queue instead
  // of dropping, so a slow consumer slows the whole chain. Off for live devices.
  bool lossless = false;
  // At shutdown a lagging sink gets this long to drain; frames still queued after it are dropped
  // (and counted). Ignored when lossless.
  double sink_drain_timeout_s = 1.0;
  // true: start() makes no threads; the owner calls service() (a LivePool serving many streams on
  // a few threads). The sink is then written from that thread, as each frame is made (no frame
  // queue), and must not block.
  bool external_threads = false;
  // Avatar controls (ARKit blendshapes, VRM visemes) per frame; controls.enabled = false leaves them out.
  models::ControlsConfig controls;
  // Calibration shared by many streams of one model (e.g. a pool); null: computed in the constructor.
  const models::ControlCalibration* calibration = nullptr;
};

struct LatencyStats {
  uint64_t n = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
};

// Counters are atomics: stats() may be read from any thread while the stream runs (each field is
// current, the set is not one instant); after finish() it is final.
struct LiveStats {
  uint64_t frames_emitted = 0;       // frames the sink took
  uint64_t audio_blocks_dropped = 0; // audio queue full (analysis too slow)
  uint64_t frames_dropped = 0;       // frame queue full (sink too slow)
  uint64_t xruns = 0;                // device overflow flags
  uint64_t audio_blocks_discarded = 0;  // queued but not analysed because stop() was called
  int64_t samples_in = 0;            // 16 kHz samples analysed
  uint64_t frames_analysed = 0;
  uint64_t analysis_wakeups = 0, sink_wakeups = 0;  // idle sleeps ended (own threads only)
  double compute_max_ms = 0, compute_mean_ms = 0;  // analysis time per frame
  LatencyStats latency;              // capture of the pose's own audio -> sink write (compare: budget)
  LatencyStats newest_latency;       // capture of the newest sample used -> sink write (block fill + compute + queues)
  LatencyStats service_latency;      // arrival of the block that completed the frame -> sink write (compute + queues)
  std::string sink_error;
};

// Lifetimes: the model must outlive the pipeline (its codebook is read in place); the sink given to
// start() must outlive finish()/stop() (or the pipeline). Threads: one producer pushes into
// input() (the audio callback); stats() from any thread; everything else from the owner's thread.
struct PoolBatch;

class LivePipeline {
 public:
  LivePipeline(const models::Model& model, const LiveConfig& config);
  ~LivePipeline();
  BlockQueue& input() { return *input_; }

  // Starts analysis and sink threads; source_rate_hz = the rate of the blocks pushed into input().
  void start(double source_rate_hz, FrameSink* sink);
  // End of input: analyse what remains (zero padding as offline), flush the smoother, drain the sink.
  void finish();
  // Stop now (SIGINT / device error): audio still queued is discarded (counted), the frames already
  // analysed are flushed through the smoother and drained to the sink. Idempotent; then as finish().
  void stop();
  LiveStats stats() const;
  // Service latency over every frame of several finished streams (one histogram, not per stream).
  static LatencyStats merged_service_latency(const std::vector<const LivePipeline*>& pipes);
  bool sink_failed() const { return sink_failed_.load(); }
  // external_threads: one non-blocking turn of analysis and delivery; true if it did any work.
  bool service();
  bool done() const { return sink_done_.load(); }
  // End of input without waiting (the pool finishes the stream).
  void end_input() { input_done_ = true; }

  int delay_frames() const { return smoother_.delay(); }
  double half_window_s() const;
  double smoother_delay_s() const;
  double resampler_delay_s() const { return resampler_ ? resampler_->delay_s() : 0.0; }  // after start()
  double measure_compute_s();  // one warm-up frame, timed (before start)
  const std::vector<float>& recorded() const { return record_; }
  const FrameLayout& layout() const { return layout_; }
  const models::ControlCalibration& calibration() const { return mapper_.calibration(); }

 private:
  friend class LivePool;
  friend class StreamPool;
  friend struct PoolBatch;
  void analysis_loop();
  void sink_loop();
  bool analysis_step();
  bool sink_step();
  void handle_block(const AudioBlock& b);
  void finish_analysis();
  void deliver(FaceFrame& f);
  void append_samples(const float* x, size_t n, double capture_time_s, int64_t clock_sample);
  void analyse_ready_frames(bool final);
  void analyse_frame(int64_t m);
  double begin_frame(int64_t m);
  void end_frame(int64_t m, double compute_s);
  void stage_frame(int64_t m);
  void complete_staged(double batch_share_s);
  void emit_pose(const double* pcs, int64_t pose);
  double capture_time_of(int64_t sample) const;
  // Steady time before which no block completing the next frame can arrive from a paced source
  // (0: poll now; +inf: analysis finished).
  double input_expected_s() const;

  const models::Model& model_;
  LiveConfig config_;
  dsp::AnalysisConfig ac_;
  std::unique_ptr<BlockQueue> input_;
  moodycamel::ConcurrentQueue<FaceFrame> frames_;
  std::unique_ptr<moodycamel::ProducerToken> frame_token_;
  std::unique_ptr<StreamResampler> resampler_;
  double source_rate_hz_ = 0;
  FrameSink* sink_ = nullptr;

  dsp::LsfAnalyzer analyzer_;
  models::Weighter weighter_;
  double energy_ref_db_ = 0.0;  // live E_ref of the energy term: max(P, loudest LPC frame so far), dB
  dsp::CausalTriangular smoother_;
  models::ControlMapper mapper_;
  FrameLayout layout_;
  std::vector<float> ring_;            // 16 kHz samples, power-of-two ring
  int64_t ring_mask_ = 0;
  int64_t n_samples_ = 0;              // 16 kHz samples received
  int64_t next_frame_ = 0;             // next analysis frame m
  std::vector<float> window_buf_;
  std::vector<double> lsf_, pcs_, smoothed_, energy_ring_;
  std::vector<double> clock_time_;     // per input block: (16 kHz sample index, capture time) ring
  std::vector<int64_t> clock_sample_;
  size_t clock_pos_ = 0;
  double ratio_ = 1.0;                 // 16000 / source rate
  FaceFrame frame_;
  int c_ll_ = -1, c_ul_ = -1;
  std::vector<float> record_;

  int64_t last_clock_frame_ = -1;      // newest device frame of the last callback seen (analysis side)
  double last_arrival_s_ = 0;          // steady time that callback ran
  int64_t callback_frames_ = 0;        // frames per callback, from the last two callbacks
  bool paced_ = false;                 // callbacks arrive at about real time (not a fast file)
  moodycamel::LightweightSemaphore frames_ready_{0, 0};  // analysis -> own sink thread: a frame is queued
  AudioBlock block_;               // analysis side scratch
  FaceFrame sink_frame_;           // sink side scratch
  bool sink_write_failed_ = false;
  double drain_started_s_ = -1.0;      // when analysis finished (drain deadline)
  bool started_ = false, pooled_ = false;
  PoolBatch* batch_ = nullptr;       // a pool's: this stream's frames are weighed in it (full-pass weighters)
  bool staged_ = false;              // a frame waits in batch_
  double staged_compute_s_ = 0;      // its analysis time so far
  std::thread analysis_thread_, sink_thread_;
  std::atomic<bool> input_done_{false}, analysis_done_{false}, sink_done_{false}, sink_failed_{false}, stop_requested_{false};
  std::atomic<uint64_t> blocks_discarded_{0};
  std::atomic<int64_t> samples_published_{0};
  std::atomic<uint64_t> frames_dropped_{0}, frames_emitted_{0}, frames_analysed_{0};
  std::atomic<uint64_t> analysis_wakeups_{0}, sink_wakeups_{0};
  std::atomic<double> compute_max_s_{0}, compute_sum_s_{0};
  // 0.1 ms bins up to 2 s, written by the sink side only (relaxed atomics: stats() reads them live)
  std::unique_ptr<std::atomic<uint32_t>[]> latency_hist_, newest_hist_, service_hist_;
  std::atomic<double> latency_max_ms_{0}, newest_max_ms_{0}, service_max_ms_{0};
  std::string sink_error_;
};

// A pool worker's frames in flight: streams whose weighter runs the full Eq. 5 pass (max_candidates
// over 256 or 0, or bounded_search off) queue a frame at a time here, up to the analysis of its LSFs; run() weighs them with
// one pass over the codebook (models::WeighterBatch: bit for bit what each would get alone), then
// completes each stream's frame (smoother, pose, sink), which may queue its next. The worker runs it
// when full and at the end of each round. fit() allocates; run() is real-time safe.
struct PoolBatch {
  explicit PoolBatch(int capacity) : batch(capacity) {}
  void fit(const models::Codebook& codebook);  // room for its frames
  bool run();                       // true if any frame was weighed
  models::WeighterBatch batch;
  std::vector<LivePipeline*> staged, done;
  size_t n_staged = 0;
};
inline constexpr int kPoolBatchFrames = 8;  // frames per shared pass (bench_live --batch)

// Many live streams on a few threads: each worker services its share of the pipelines (made with
// external_threads) in turn; after a round with nothing to do it sleeps until the earliest time one
// of its streams can next complete a frame (0.5 ms polls once that time has passed). Add pipelines
// before start(); stop() ends every stream's input, drains them and joins the workers. Each worker's
// streams share one weigher scratch (models::WeighterScratch), so that it stays in that core's
// cache from stream to stream; stop() gives each its own back.
class LivePool {
 public:
  // batch_frames: frames of full-pass streams weighed per shared codebook pass (PoolBatch); <= 1: each alone.
  explicit LivePool(int n_threads, int batch_frames = kPoolBatchFrames)
      : n_threads_(n_threads < 1 ? 1 : n_threads), batch_frames_(batch_frames) {}
  ~LivePool() { stop(); }
  void add(LivePipeline* p);
  void start();
  void stop();
  int64_t batched_frames() const { return batched_frames_; }  // weighed in a shared pass (after stop())

 private:
  int n_threads_;
  std::vector<LivePipeline*> pipes_;
  std::vector<std::thread> workers_;
  std::vector<std::unique_ptr<models::WeighterScratch>> scratch_;  // one per worker
  std::vector<std::unique_ptr<PoolBatch>> batches_;                // one per worker (batch_frames > 1)
  std::atomic<bool> stopping_{false};
  int batch_frames_;
  int64_t batched_frames_ = 0;
};

}  // namespace speechface::engine
