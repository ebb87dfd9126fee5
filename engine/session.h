// speechface engine: one live run, start to summary: the policy around a LivePipeline that every
// user of a live stream needs (the CLI's `live` and `demo`, the server's microphone feed).
//
//   - lossless file mode (a file as fast as possible: nothing dropped) or paced, as a device;
//   - the latency budget: device buffer + resampler delay + half the analysis window + smoother
//     delay + compute per frame;
//   - a device watchdog (no callbacks for watchdog_s: the device is gone or stalled);
//   - the stop order: a device error abandons the source (a dead server can hang its teardown),
//     the source stops before the pipeline finishes; a stop request discards queued audio
//     (LivePipeline::stop), end of input and --duration analyse everything (finish);
//   - the analysed audio kept for --record.
// The source comes from a factory (the edge: io's devices and file playback) and the sink is the
// caller's; both must outlive run().
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "live.h"
#include "source.h"

namespace speechface::engine {

struct SessionConfig {
  LiveConfig live;
  bool device = true;         // a capture device (watchdog, --duration by wall clock); false: a file
  bool lossless = false;      // a file as fast as possible: analysis waits instead of dropping
  double duration_s = 0;      // devices: stop after this long (0 = until stopped); files cut by their source
  double watchdog_s = 2.0;    // devices: no callbacks for this long ends the run with an error
  double record_s = 0;        // > 0: keep up to this much of the analysed (16 kHz) audio
};

struct LatencyBudget {
  double device_s = 0, resampler_s = 0, half_window_s = 0, smoother_s = 0, compute_s = 0;
  int smoother_frames = 0;
  double total_s() const { return device_s + resampler_s + half_window_s + smoother_s + compute_s; }
  std::string text() const;  // "64.4 ms = device buffer 16.0 ms + ..."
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
  // Opens the source (throws what the factory throws) and measures compute per frame.
  LiveSession(const models::Model& model, const SessionConfig& config, const SourceFactory& make_source, FrameSink& sink);
  ~LiveSession();
  const LatencyBudget& budget() const { return budget_; }
  std::string describe() const;  // "<source> at <rate> Hz -> <sink>"
  std::string capture_stamps() const { return source_->capture_stamps(); }  // "adc" | "callback" (Source)
  const models::ControlCalibration& calibration() const { return pipe_->calibration(); }
  // Runs until end of input, --duration, *stop_flag != 0, a sink failure or a device error.
  SessionOutcome run(const std::atomic<int>* stop_flag);
  const std::vector<float>& recorded() const { return pipe_->recorded(); }
  double analysis_rate_hz() const { return rate_hz_; }  // the model's analysis rate (recorded() is at it)

 private:
  SessionConfig config_;
  FrameSink& sink_;
  std::unique_ptr<LivePipeline> pipe_;
  std::unique_ptr<Source> source_;
  LatencyBudget budget_;
  double rate_hz_ = 0;
};

// The one-line summary `live` prints at the end.
std::string summary_text(const LiveStats& stats, double analysis_rate_hz);

}  // namespace speechface::engine
