// `speechface live`: a microphone (or a file played live) -> 60 Hz face frames into a sink.
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "io/capture.h"
#include "io/files.h"
#include "io/playback.h"
#include "io/sinks.h"
#include "live.h"

namespace speechface::cli {

std::unique_ptr<engine::Source> source_for(const LiveOptions& opt, engine::BlockQueue& q) {
  if (!opt.input.empty()) return io::open_file_source(opt.input, opt.realtime, opt.block_frames, q, opt.duration_s);
  io::CaptureConfig cc;
  cc.backend = io::parse_backend(opt.backend);
  cc.device = opt.device;
  cc.rate_hz = opt.rate_hz;
  cc.block_frames = opt.block_frames;
  return io::open_capture(cc, q);
}

int run_pipeline(const LiveOptions& opt, const models::Model& model_loaded,
                 std::unique_ptr<engine::Source> (*make_source)(const LiveOptions&, engine::BlockQueue&), engine::FrameSink& sink) {
  install_signals();
  engine::SessionConfig sc;
  sc.stream = opt.stream;
  sc.stream.controls = controls_config(opt.controls_config, opt.no_controls);
  const auto preset = cli_preset(model_loaded, sc.stream, opt.low_latency, opt.model);
  const models::Model& model = *preset.model;
  sc.stream = preset.config;
  if (opt.model.empty() && !opt.quiet) std::cerr << (preset.model != &model_loaded ? "live: built-in low-latency model (20 ms window)\n" : "live: built-in model\n");
  sc.device = opt.input.empty() && opt.backend != "memory";
  sc.lossless = !opt.input.empty() && !opt.realtime;  // a file as fast as possible: nothing dropped
  sc.duration_s = opt.duration_s;
  if (!opt.record.empty()) sc.queue.record_max_s = opt.duration_s > 0 ? opt.duration_s + 5 : 600;
  engine::LiveSession session(model, sc, [&](engine::BlockQueue& q) { return make_source(opt, q); }, sink);
  if (!opt.quiet) {
    if (sc.stream.controls.enabled) std::cerr << "live: controls: " << models::describe_support(session.calibration()) << "\n";
    std::cerr << "live: " << session.describe() << "\n";
    std::cerr << "live: latency budget " << session.budget().text() << "\n";
  }
  const auto out = session.run(&g_signal);
  // RtAudio's JACK shutdown handler writes to std::cerr from libjack's thread, and the thread it starts
  // to close the stream cancels that one (pthread_cancel), sometimes mid-write: libstdc++ then sets
  // badbit on std::cerr, and every later message (the error, the summary) would vanish. Clear it.
  std::cerr.clear();
  const auto& st = out.stats;
  if (!opt.record.empty()) io::write_wav(opt.record, session.recorded(), static_cast<int>(session.analysis_rate_hz()), /*float32=*/true);
  if (!opt.quiet) {
    std::cerr << "live: summary: " << engine::summary_text(st, session.analysis_rate_hz()) << "; capture stamps "
              << session.capture_stamps() << "\n";
    if (out.stopped) std::cerr << "live: stopped by signal " << g_signal.load() << "\n";
  }
  if (!st.sink_error.empty()) {
    std::cerr << "speechface: " << (out.sink_failed ? "error: " : "warning: ") << "sink " << sink.description() << ": " << st.sink_error << "\n";
    if (out.sink_failed) return 1;
  }
  if (!out.error.empty()) {
    std::cerr << "speechface: error: " << out.error << "\n";
    return 1;
  }
  return 0;
}

void apply_low_latency(LiveOptions& lo, bool block_given) {
  if (!block_given) lo.block_frames = engine::kLowLatencyBlockFrames;
  lo.low_latency = true;
}

int run_live(const LiveOptions& opt) {
  if (opt.list_devices) {
    for (const char* b : {"portaudio", "rtaudio"}) {
      if (opt.backend != b && opt.backend != "portaudio" && opt.backend != "rtaudio") continue;
      try {
        const auto devices = io::list_devices(io::parse_backend(b));
        std::string apis;
        for (const auto& a : io::host_apis(io::parse_backend(b))) apis += (apis.empty() ? "" : ", ") + a;
        std::printf("%s: %zu devices; host APIs: %s\n", b, devices.size(), apis.empty() ? "none" : apis.c_str());
        for (const auto& d : devices)
          std::printf("  [%d] %s (%s) inputs %d, default %.0f Hz\n", d.index, d.name.c_str(), d.host_api.c_str(),
                      d.max_input_channels, d.default_rate_hz);
      } catch (const std::exception& e) {
        std::printf("%s: unavailable: %s\n", b, e.what());
      }
    }
    return 0;
  }
  const auto& model = load_model_or_builtin(opt.model);
  auto sink = io::make_sink(opt.sink, opt.out, opt.sink_options);
  return run_pipeline(opt, model, &source_for, *sink);
}

namespace {
struct LiveFlags {
  LiveOptions lo;
  bool low_latency = false;
};
}  // namespace

Subcommand add_live(CLI::App& app) {
  auto f = std::make_shared<LiveFlags>();
  auto* live = app.add_subcommand("live", "the live engine: microphone (or file) -> 60 Hz face frames");
  live->add_option("--model", f->lo.model, "model file (default: the built-in model)");
  live->add_option("--backend", f->lo.backend, "portaudio | rtaudio")->capture_default_str();
  live->add_option("--device", f->lo.device, "input device as --list-devices shows it (\"name (host API)\"), its name or a part, or its index; default input if empty");
  live->add_option("--rate", f->lo.rate_hz, "device rate in Hz (0 = device default)")->capture_default_str();
  live->add_option("--block", f->lo.block_frames, "device buffer in frames")->capture_default_str()->check(CLI::Range(16, 8192));
  live->add_option("--sink", f->lo.sink, "csv | jsonl | udp://host:port | osc://host:port | vmc://host[:port] (VMC protocol, port 39539)")->capture_default_str();
  live->add_option("--vmc-names", f->lo.sink_options.vmc_names, "vmc:// name set: vrm0 (A I U E O) | vrm1 (aa ih ou ee oh) | arkit (blendshapes)")
      ->capture_default_str()->check(CLI::IsMember({"vrm0", "vrm1", "arkit"}));
  live->add_option("--controls-config", f->lo.controls_config, "JSON: per-control gain, smoothing_ms, rename (docs in README)");
  live->add_flag("--no-controls", f->lo.no_controls,
                 "leave the avatar controls out (frames then carry points, PCs, aperture only). Controls: ARKit jawOpen "
                 "mouthClose mouthFunnel mouthPucker mouthStretch/Smile/LowerDown/UpperUp Left/Right, visemes aa ih ou ee oh; "
                 "width-based ones need LC/RC corner points, rounding needs protrusion (x) or corners; the measures a "
                 "model supports are printed at start");
  live->add_option("--out", f->lo.out, "write the csv/jsonl frames to this file instead of stdout");
  live->add_option("--duration", f->lo.duration_s, "stop after this many seconds (a file: of its audio; 0 = until SIGINT / end of input)")->capture_default_str();
  live->add_option("--input", f->lo.input, "a speech file instead of a device");
  live->add_flag("--realtime", f->lo.realtime, "pace --input in real time (default: as fast as possible)");
  live->add_flag("--list-devices", f->lo.list_devices, "print what each backend sees and exit");
  live->add_option("--record", f->lo.record, "also write the 16 kHz input the pipeline analysed to this WAV");
  live->add_option("--smoother-ms", f->lo.stream.triangle_ms, "causal (or held, with --low-latency) triangle length (ms)")->capture_default_str()->check(CLI::Range(1.0, 1000.0));
  live->add_option("--speech-threshold-db", f->lo.stream.speech_threshold_db, "speech flag: frame energy above this dBFS")->capture_default_str();
  live->add_flag("--quiet", f->lo.quiet, "no budget or summary on stderr");
  live->add_flag("--low-latency", f->low_latency,
                 "the held triangle (1 frame of smoother delay instead of 2), the built-in model's 20 ms twin (a --model keeps "
                 "its window) and a 64-frame device buffer: about 22 ms sooner than the default, dev aperture r within 0.01 "
                 "(docs/ACCURACY.md section 6)");
  live->add_option("--max-candidates", f->lo.stream.weighter.max_candidates, "softmax over the K nearest codewords (0 = whole codebook)")
      ->capture_default_str()->check(CLI::Range(0, 1 << 30));

  return {live, [f, live] {
            if (f->low_latency) apply_low_latency(f->lo, live->count("--block") > 0);
            return run_live(f->lo);
          }};
}

}  // namespace speechface::cli
