// `speechface live` and `speechface demo`.
#include "live_cmd.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <stdexcept>
#include <thread>

#include "io/files.h"
#include "io/plot.h"
#include "models/model.h"

#ifndef SPEECHFACE_SOURCE_DIR
#define SPEECHFACE_SOURCE_DIR "."
#endif

namespace speechface::cli {
namespace {

std::atomic<int> g_signal{0};
void on_signal(int sig) { g_signal.store(sig); }

void install_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);  // a closed stdout becomes EPIPE on write: the sink reports it
}

std::string ms(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f ms", 1000.0 * s);
  return b;
}

// Collects frames for the demo's plot while passing them on.
class TeeSink final : public io::FrameSink {
 public:
  TeeSink(io::FrameSink* inner, int c_ul, int c_ll) : inner_(inner), c_ul_(c_ul), c_ll_(c_ll) {}
  void begin(const io::FrameLayout& layout) override { inner_->begin(layout); }
  bool write(const io::FaceFrame& f) override {
    t.push_back(f.pose_time_s);
    if (f.has_controls) controls.emplace_back(f.controls, f.controls + models::kNumControls);
    aperture.push_back(f.aperture_mm);
    if (c_ul_ >= 0) ul.push_back(f.points[c_ul_]);
    if (c_ll_ >= 0) ll.push_back(f.points[c_ll_]);
    speech.push_back(f.speech);
    return inner_->write(f);
  }
  bool finish() override { return inner_->finish(); }
  std::string error() const override { return inner_->error(); }
  std::string description() const override { return inner_->description(); }
  std::vector<double> t, aperture, ul, ll;
  std::vector<bool> speech;
  std::vector<std::vector<float>> controls;

 private:
  io::FrameSink* inner_;
  int c_ul_, c_ll_;
};

}  // namespace

std::unique_ptr<io::Source> source_for(const LiveOptions& opt, io::BlockQueue& q) {
  if (!opt.input.empty()) return io::open_file_source(opt.input, 16000, opt.realtime, opt.block_frames, q, opt.duration_s);
  io::CaptureConfig cc;
  cc.backend = io::parse_backend(opt.backend);
  cc.device = opt.device;
  cc.rate_hz = opt.rate_hz;
  cc.block_frames = opt.block_frames;
  return io::open_capture(cc, q);
}

int run_pipeline(const LiveOptions& opt, const models::Model& model, std::unique_ptr<io::Source> (*make_source)(const LiveOptions&, io::BlockQueue&),
                 io::FrameSink& sink) {
  install_signals();
  engine::LiveConfig lc = opt.live;
  lc.controls = controls_config(opt.controls_config, opt.no_controls);
  lc.lossless = !opt.input.empty() && !opt.realtime;  // a file as fast as possible: nothing dropped
  if (!opt.record.empty() && lc.record_max_s <= 0) lc.record_max_s = opt.duration_s > 0 ? opt.duration_s + 5 : 600;
  engine::LivePipeline pipe(model, lc);
  if (!opt.quiet && lc.controls.enabled) std::cerr << "live: controls: " << models::describe_support(pipe.calibration()) << "\n";
  auto source = make_source(opt, pipe.input());
  const double compute_s = pipe.measure_compute_s();
  const double budget = source->buffer_latency_s() + pipe.half_window_s() + pipe.smoother_delay_s() + compute_s;
  if (!opt.quiet) {
    std::cerr << "live: " << source->description() << " at " << source->rate_hz() << " Hz -> " << sink.description() << "\n";
    std::cerr << "live: latency budget " << ms(budget) << " = device buffer " << ms(source->buffer_latency_s())
              << " + half window " << ms(pipe.half_window_s()) << " + smoother delay " << ms(pipe.smoother_delay_s())
              << " (" << pipe.delay_frames() << " frames, compensated in pose time) + compute " << ms(compute_s) << "\n";
  }
  pipe.start(source->rate_hz(), &sink);
  source->start();
  const auto t0 = std::chrono::steady_clock::now();
  std::string error;
  uint64_t last_callbacks = 0;
  auto last_progress = t0;
  const bool is_device = opt.input.empty();
  while (true) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const auto now = std::chrono::steady_clock::now();
    const double elapsed = std::chrono::duration<double>(now - t0).count();
    if (g_signal.load()) break;
    if (source->finished()) break;
    if (opt.input.empty() && opt.duration_s > 0 && elapsed >= opt.duration_s) break;  // files: cut to --duration of audio
    if (pipe.sink_failed()) break;
    error = source->error();
    if (!error.empty()) break;
    if (is_device) {  // a device that stops delivering: no callbacks for 2 s
      const uint64_t cb = pipe.input().n_callbacks.load();
      if (cb != last_callbacks) {
        last_callbacks = cb;
        last_progress = now;
      } else if (std::chrono::duration<double>(now - last_progress).count() > 2.0) {
        error = source->description() + ": no audio for 2 s (device gone or stalled)";
        break;
      }
    }
  }
  if (!error.empty()) source->abandon();  // a dead server can hang stream teardown: leave it to exit
  source->stop();
  pipe.finish();
  const auto st = pipe.stats();
  if (!opt.record.empty()) io::write_wav(opt.record, pipe.recorded(), 16000, /*float32=*/true);
  if (!opt.quiet) {
    std::fprintf(stderr,
                 "live: summary: %llu frames emitted (%lld samples, %.2f s of audio), drops: audio queue %llu blocks, "
                 "frame queue %llu frames; xruns %llu; capture-to-emit latency (pose audio) p50 %.1f ms, p99 %.1f ms, "
                 "max %.1f ms (%llu frames); newest sample to emit p50 %.1f ms, p99 %.1f ms; compute per frame mean "
                 "%.3f ms, max %.3f ms; idle wake-ups analysis %llu, sink %llu\n",
                 static_cast<unsigned long long>(st.frames_emitted), static_cast<long long>(st.samples_in),
                 st.samples_in / 16000.0, static_cast<unsigned long long>(st.audio_blocks_dropped),
                 static_cast<unsigned long long>(st.frames_dropped), static_cast<unsigned long long>(st.xruns),
                 st.latency.p50_ms, st.latency.p99_ms, st.latency.max_ms, static_cast<unsigned long long>(st.latency.n),
                 st.newest_latency.p50_ms, st.newest_latency.p99_ms,
                 st.compute_mean_ms, st.compute_max_ms, static_cast<unsigned long long>(st.analysis_wakeups),
                 static_cast<unsigned long long>(st.sink_wakeups));
    if (g_signal.load()) std::cerr << "live: stopped by signal " << g_signal.load() << "\n";
  }
  if (!st.sink_error.empty()) {
    std::cerr << "speechface: " << (pipe.sink_failed() ? "error: " : "warning: ") << "sink " << sink.description() << ": " << st.sink_error << "\n";
    if (pipe.sink_failed()) return 1;
  }
  if (!error.empty()) {
    std::cerr << "speechface: error: " << error << "\n";
    return 1;
  }
  return 0;
}

int run_live(const LiveOptions& opt) {
  if (opt.list_devices) {
    for (const char* b : {"portaudio", "rtaudio"}) {
      if (opt.backend != b && opt.backend != "portaudio" && opt.backend != "rtaudio") continue;
      try {
        const auto devices = io::list_devices(io::parse_backend(b));
        std::printf("%s: %zu devices\n", b, devices.size());
        for (const auto& d : devices)
          std::printf("  [%d] %s (%s) inputs %d, default %.0f Hz\n", d.index, d.name.c_str(), d.host_api.c_str(),
                      d.max_input_channels, d.default_rate_hz);
      } catch (const std::exception& e) {
        std::printf("%s: unavailable: %s\n", b, e.what());
      }
    }
    return 0;
  }
  const std::string path = opt.model.empty() ? builtin_model_path() : opt.model;
  const auto model = models::load_model(path);
  if (opt.model.empty() && !opt.quiet) std::cerr << "live: built-in model " << path << "\n";
  auto sink = io::make_sink(opt.sink, opt.out, opt.sink_options);
  return run_pipeline(opt, model, &source_for, *sink);
}

std::string builtin_model_path() {
  const char* env = std::getenv("SPEECHFACE_BUILTIN_MODEL");
  if (env) return env;
  return std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm";
}

models::ControlsConfig controls_config(const std::string& path, bool disabled) {
  models::ControlsConfig c;
  if (!path.empty()) c = models::parse_controls_config(io::read_text_file(path), path);
  if (disabled) c.enabled = false;
  return c;
}

namespace {

const char* kDemoText =
    "Speech driven face synthesis. My mouth opens for the vowels and closes for the bilabials: "
    "papa, mama, baby, a big bad bear. Five wise fish swim by the pier.";

std::vector<float> demo_speech(const std::string& text) {
  char tmpl[] = "/tmp/speechface-demo-XXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd < 0) throw std::runtime_error("demo: cannot make a temporary file");
  ::close(fd);
  const std::string wav = std::string(tmpl) + ".wav";
  std::rename(tmpl, wav.c_str());
  std::string quoted;
  for (char c : text) quoted += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  const std::string cmd = "espeak-ng -v en-us -s 140 -w '" + wav + "' '" + quoted + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    std::remove(wav.c_str());
    throw std::runtime_error("demo: espeak-ng failed or is not installed (run scripts/setup.sh)");
  }
  auto samples = io::read_audio(wav, 16000);
  std::remove(wav.c_str());
  return samples;
}

std::vector<float> g_demo_samples;
std::unique_ptr<io::Source> demo_source(const LiveOptions& opt, io::BlockQueue& q) {
  if (!opt.input.empty() || !opt.device.empty() || opt.backend != "memory") return source_for(opt, q);
  return io::open_memory_source(g_demo_samples, 16000, true, opt.block_frames, q, "built-in speech (espeak-ng)");
}
}  // namespace

int run_demo(const DemoOptions& d) {
  LiveOptions opt;
  opt.model = d.model.empty() ? builtin_model_path() : d.model;
  if (!io::file_exists(opt.model)) throw std::runtime_error("demo: model " + opt.model + " not found");
  const auto model = models::load_model(opt.model);
  std::cerr << "demo: model " << opt.model << " (" << model.codebook.n_codewords() << " codewords, "
            << model.pca.n_components << " PCs, " << model.point_columns.size() / 3 << " points)\n";
  if (d.mic) {
    opt.backend = "portaudio";
    opt.duration_s = d.duration_s > 0 ? d.duration_s : 10;
    std::cerr << "demo: listening on the default microphone for " << opt.duration_s << " s\n";
  } else {
    opt.backend = "memory";
    g_demo_samples = demo_speech(d.text.empty() ? kDemoText : d.text);
    std::cerr << "demo: built-in speech: " << g_demo_samples.size() / 16000.0 << " s from espeak-ng, played in real time\n";
  }
  opt.sink = d.sink;
  opt.out = d.out;
  opt.controls_config = d.controls_config;
  opt.sink_options = d.sink_options;
  auto inner = io::make_sink(opt.sink, opt.out, opt.sink_options);
  auto col = [&](const std::string& name) {
    for (size_t i = 0; i < model.point_columns.size(); ++i)
      if (model.point_columns[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int c_ul = col("UL_z") >= 0 ? col("UL_z") : col("UL_y"), c_ll = col("LL_z") >= 0 ? col("LL_z") : col("LL_y");
  TeeSink tee(inner.get(), c_ul, c_ll);
  const int rc = run_pipeline(opt, model, &demo_source, tee);
  if (!d.svg.empty() && !tee.t.empty()) {
    const auto slash = d.svg.find_last_of('/');
    if (slash != std::string::npos) ::mkdir(d.svg.substr(0, slash).c_str(), 0755);
    io::write_svg_plot(d.svg, "speechface demo: synthesized lip trajectories from the live pipeline (causal triangular smoothing)", tee.t,
                       {{"upper lip, vertical (mm)", "#2c3e50", tee.ul},
                        {"lower lip, vertical (mm)", "#2980b9", tee.ll},
                        {"lip aperture UL - LL (mm)", "#c0392b", tee.aperture}},
                       tee.speech);
    std::cerr << "demo: wrote " << d.svg << "\n";
  }
  if (!d.controls_svg.empty() && tee.controls.size() == tee.t.size() && !tee.t.empty()) {
    // Controls beside the aperture (scaled to [0, 1] over the run) on one axis.
    double lo = 1e300, hi = -1e300;
    for (double a : tee.aperture) if (std::isfinite(a)) lo = std::min(lo, a), hi = std::max(hi, a);
    std::vector<double> ap01;
    for (double a : tee.aperture) ap01.push_back(hi > lo ? (a - lo) / (hi - lo) : 0.0);
    auto series = [&](int c) {
      std::vector<double> y;
      for (const auto& row : tee.controls) y.push_back(row[c]);
      return y;
    };
    const auto slash = d.controls_svg.find_last_of('/');
    if (slash != std::string::npos) ::mkdir(d.controls_svg.substr(0, slash).c_str(), 0755);
    io::write_svg_plot(d.controls_svg, "speechface demo: avatar controls (0-1) beside the lip aperture (scaled to 0-1)", tee.t,
                       {{"lip aperture (scaled)", "#bbbbbb", ap01},
                        {"jawOpen", "#c0392b", series(models::kJawOpen)},
                        {"mouthClose", "#2c3e50", series(models::kMouthClose)},
                        {"mouthPucker", "#8e44ad", series(models::kMouthPucker)},
                        {"mouthSmileLeft", "#27ae60", series(models::kMouthSmileLeft)},
                        {"viseme aa", "#e67e22", series(models::kVisemeAa)}},
                       tee.speech);
    std::cerr << "demo: wrote " << d.controls_svg << "\n";
  }
  return rc;
}

}  // namespace speechface::cli
