// speechface engine: one live run, start to summary, on threads of its own: the policy around a
// Stream that every user of a device or a file played live needs (the CLI's `live`, `demo` and
// `latency`, the server's microphone feed).
//
//   source (audio callback | file thread) --BlockQueue (lock-free)--> analysis thread (QueuedStream::next)
//   --frame queue (lock-free)--> sink thread -> FrameSink
//
//   - the sink may block without stalling analysis: frames it cannot take are dropped and counted
//     (lossless: a file as fast as possible, analysis waits for room instead);
//   - idle threads do not spin: the analysis thread sleeps until the callback that completes the next
//     frame is due (QueuedStream::input_expected_s; 0.5 ms polls after that, and always for a source
//     faster than real time), the sink thread waits on a semaphore the analysis thread posts per
//     frame; the audio callback itself never signals anyone;
//   - the latency budget (Stream::latency_budget with the device's buffer);
//   - a device watchdog (no callbacks for watchdog_s: the device is gone or stalled);
//   - the stop order: a device error abandons the source (a dead server can hang its teardown), the
//     source stops before the stream's input ends; a stop request discards queued audio
//     (QueuedStream::stop), end of input and --duration analyse everything.
// The source comes from a factory (the edge: io's devices and file playback) and the sink is the
// caller's; both must outlive run().
#pragma once

#include <atomic>
#include <concurrentqueue/concurrentqueue.h>
#include <concurrentqueue/lightweightsemaphore.h>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "latency.h"
#include "source.h"
#include "queued_stream.h"

namespace speechface::engine {

struct SessionConfig {
  StreamConfig stream;
  QueuedStreamConfig queue;          // the audio queue, and --record
  bool device = true;                // a capture device (watchdog, --duration by wall clock); false: a file
  bool lossless = false;             // a file as fast as possible: analysis waits for the sink instead of dropping
  double sink_drain_timeout_s = 1.0; // at the end a lagging sink gets this long; then drops (not lossless)
  double duration_s = 0;             // devices: stop after this long (0 = until stopped); files cut by their source
  double watchdog_s = 2.0;           // devices: no callbacks for this long ends the run with an error
};

// A session's counters: the stream's, and the delivery to the sink (latencies to the sink's write).
struct LiveStats {
  uint64_t frames_emitted = 0;          // frames the sink took
  uint64_t audio_blocks_dropped = 0;    // audio queue full (analysis too slow)
  uint64_t frames_dropped = 0;          // frame queue full (sink too slow), or the sink failed
  uint64_t xruns = 0;                   // device overflow flags
  uint64_t audio_blocks_discarded = 0;  // queued but not analysed because the run was stopped
  int64_t samples_in = 0;               // 16 kHz samples analysed
  uint64_t frames_analysed = 0;
  uint64_t analysis_wakeups = 0, sink_wakeups = 0;  // idle sleeps ended
  double compute_max_ms = 0, compute_mean_ms = 0;   // analysis time per frame
  LatencyStats latency;         // capture of the pose's own audio -> sink write (compare: budget)
  LatencyStats newest_latency;  // capture of the newest sample used -> sink write (block fill + compute + queues)
  LatencyStats service_latency; // arrival of the block that completed the frame -> sink write (compute + queues)
  std::string sink_error;
};

struct SessionOutcome {
  std::string error;       // device failure (watchdog, backend error); "" otherwise
  bool stopped = false;    // ended by the stop flag
  bool sink_failed = false;
  LiveStats stats;
};

class LiveSession {
 public:
  using SourceFactory = std::function<std::unique_ptr<Source>(BlockQueue&)>;
  // Opens the source (throws what the factory throws) and makes the stream at its rate.
  LiveSession(const models::Model& model, const SessionConfig& config, const SourceFactory& make_source, FrameSink& sink);
  ~LiveSession();
  const LatencyBudget& budget() const { return budget_; }
  std::string describe() const;  // "<source> at <rate> Hz -> <sink>"
  std::string capture_stamps() const { return source_->capture_stamps(); }  // "adc" | "callback" (Source)
  const models::ControlCalibration& calibration() const { return stream_->stream().calibration(); }
  const FrameLayout& layout() const { return stream_->stream().layout(); }  // fixed from construction: any thread
  // Runs until end of input, --duration, *stop_flag != 0, a sink failure or a device error; once.
  SessionOutcome run(const std::atomic<int>* stop_flag);
  LiveStats stats() const;  // any thread, while it runs too
  const std::vector<float>& recorded() const { return stream_->recorded(); }  // after run()
  double analysis_rate_hz() const { return rate_hz_; }  // the model's analysis rate (recorded() is at it)

 private:
  void analysis_loop();
  void sink_loop();
  bool sink_step();
  void deliver(FaceFrame& f);
  void join();

  SessionConfig config_;
  FrameSink& sink_;
  double rate_hz_ = 0;
  std::unique_ptr<BlockQueue> input_;
  std::unique_ptr<Source> source_;
  std::unique_ptr<QueuedStream> stream_;
  LatencyBudget budget_;
  moodycamel::ConcurrentQueue<FaceFrame> frames_;
  std::unique_ptr<moodycamel::ProducerToken> frame_token_;
  moodycamel::LightweightSemaphore frames_ready_{0, 0};  // analysis -> sink: a frame is queued
  std::thread analysis_thread_, sink_thread_;
  FaceFrame sink_frame_;
  std::atomic<bool> analysis_done_{false}, sink_done_{false}, sink_failed_{false};
  bool sink_write_failed_ = false;  // sink thread
  double drain_started_s_ = -1.0;   // sink thread: when analysis finished (drain deadline)
  std::string sink_error_;          // read after sink_done_
  std::atomic<uint64_t> frames_dropped_{0}, frames_emitted_{0}, analysis_wakeups_{0}, sink_wakeups_{0};
  LatencyHistogram latency_hist_, newest_hist_, service_hist_;
};

// The one-line summary `live` prints at the end.
std::string summary_text(const LiveStats& stats, double analysis_rate_hz);

}  // namespace speechface::engine
