#pragma once
#include <string>

#include "engine/live.h"
#include "io/capture.h"

namespace speechface::cli {

struct LiveOptions {
  std::string model, backend = "portaudio", device, sink = "csv", out, input, record, svg;
  double duration_s = 0;     // 0 = until SIGINT / end of input
  double rate_hz = 0;        // device rate (0 = device default)
  int block_frames = 256;
  bool realtime = false;     // file input paced in real time
  bool list_devices = false;
  bool quiet = false;        // no budget/summary on stderr
  engine::LiveConfig live;
};

int run_live(const LiveOptions& opt);

struct DemoOptions {
  std::string model, out, svg = "out/demo-lips.svg", text, sink = "csv";
  bool mic = false;
  double duration_s = 0;
};

int run_demo(const DemoOptions& opt);

}  // namespace speechface::cli
