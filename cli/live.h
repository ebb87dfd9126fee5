// speechface CLI: `speechface live`'s options and its run, shared by `demo` and `latency`.
#pragma once

#include <memory>
#include <string>

#include "common.h"
#include "engine/session.h"
#include "io/sinks.h"

namespace speechface::cli {

struct LiveOptions {
  std::string model, backend = "portaudio", device, sink = "csv", out, input, record, svg;
  std::string controls_config;  // JSON: per-control gain / smoothing / rename
  bool no_controls = false;
  io::SinkOptions sink_options;
  double duration_s = 0;     // 0 = until SIGINT / end of input
  double rate_hz = 0;        // device rate (0 = device default)
  int block_frames = 256;
  bool realtime = false;     // file input paced in real time
  bool list_devices = false;
  bool quiet = false;        // no budget/summary on stderr
  bool low_latency = false;  // the preset (engine::resolve_preset): the held triangle, the model's twin
  engine::StreamConfig stream;
};

// --low-latency (live and latency alike): the engine's preset (engine::resolve_preset, applied in
// run_pipeline) and a kLowLatencyBlockFrames device buffer unless --block is given.
void apply_low_latency(LiveOptions& lo, bool block_given);
// The device (or --input file) a LiveOptions names.
std::unique_ptr<engine::Source> source_for(const LiveOptions& opt, engine::BlockQueue& q);
// Flags -> engine::LiveSession on make_source's source into sink; prints the budget and the summary.
// model: as loaded (opt.low_latency resolves it to its twin here).
int run_pipeline(const LiveOptions& opt, const models::Model& model,
                 std::unique_ptr<engine::Source> (*make_source)(const LiveOptions&, engine::BlockQueue&), engine::FrameSink& sink);

}  // namespace speechface::cli
