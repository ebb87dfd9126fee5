#pragma once
#include <string>

#include "engine/session.h"
#include "io/capture.h"
#include "io/server.h"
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
  engine::StreamConfig stream;
};

int run_live(const LiveOptions& opt);
// --low-latency (live and latency alike): a 64-frame device buffer and a 66.6 ms causal triangle (one
// frame of smoother delay instead of two); a --block or --smoother-ms given explicitly wins.
inline constexpr int kLowLatencyBlockFrames = 64;
inline constexpr double kLowLatencyTriangleMs = 66.6;
void apply_low_latency(LiveOptions& lo, bool block_given, bool smoother_given);
// The device (or --input file) a LiveOptions names.
std::unique_ptr<engine::Source> source_for(const LiveOptions& opt, engine::BlockQueue& q);
// The model file at path, or the built-in model (embedded in the library) when path is empty.
const models::Model& load_model_or_builtin(const std::string& path);
// --controls-config (may be empty) and --no-controls -> the controls settings.
models::ControlsConfig controls_config(const std::string& path, bool disabled);

struct DemoOptions {
  std::string model, out, svg = "out/demo-lips.svg", controls_svg = "out/demo-controls.svg", text, sink = "csv";
  std::string controls_config;
  io::SinkOptions sink_options;
  bool mic = false;
  double duration_s = 0;
};

int run_demo(const DemoOptions& opt);

struct ServeOptions {
  std::string listen = "127.0.0.1:8080", model;
  io::ServeConfig server;
  std::string controls_config;
};
int run_serve(ServeOptions opt);

// `speechface latency`: tone bursts through JACK into the live engine, measured from outside.
struct LatencyOptions {
  bool jack_dummy = false;   // start (and stop) a JACK dummy server of our own at rate / period
  int rate_hz = 0;           // --jack-dummy: the server's rate (default 48000); else must match the server's
  int period_frames = 256;
  std::string backend = "portaudio", device, model, svg;
  int bursts = 100;
  int block_frames = 0;      // 0: live's default (256; 64 with --low-latency)
  bool low_latency = false, json = false;
  unsigned seed = 1;
};
int run_latency(const LatencyOptions& opt);

}  // namespace speechface::cli
