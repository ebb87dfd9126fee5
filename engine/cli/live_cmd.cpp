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

#include "engine/session.h"
#include "io/files.h"
#include "io/playback.h"
#include "io/plot.h"
#include "models/model.h"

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

// Collects frames for the demo's plot while passing them on.
class TeeSink final : public engine::FrameSink {
 public:
  TeeSink(engine::FrameSink* inner, int c_ul, int c_ll) : inner_(inner), c_ul_(c_ul), c_ll_(c_ll) {}
  void begin(const engine::FrameLayout& layout) override { inner_->begin(layout); }
  bool write(const engine::FaceFrame& f) override {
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
  engine::FrameSink* inner_;
  int c_ul_, c_ll_;
};

}  // namespace

std::unique_ptr<engine::Source> source_for(const LiveOptions& opt, engine::BlockQueue& q) {
  if (!opt.input.empty()) return io::open_file_source(opt.input, opt.realtime, opt.block_frames, q, opt.duration_s);
  io::CaptureConfig cc;
  cc.backend = io::parse_backend(opt.backend);
  cc.device = opt.device;
  cc.rate_hz = opt.rate_hz;
  cc.block_frames = opt.block_frames;
  return io::open_capture(cc, q);
}

// Flags -> engine::LiveSession; prints the budget and the summary.
int run_pipeline(const LiveOptions& opt, const models::Model& model,
                 std::unique_ptr<engine::Source> (*make_source)(const LiveOptions&, engine::BlockQueue&), engine::FrameSink& sink) {
  install_signals();
  engine::SessionConfig sc;
  sc.stream = opt.stream;
  sc.stream.controls = controls_config(opt.controls_config, opt.no_controls);
  sc.device = opt.input.empty() && opt.backend != "memory";
  sc.lossless = !opt.input.empty() && !opt.realtime;  // a file as fast as possible: nothing dropped
  sc.duration_s = opt.duration_s;
  if (!opt.record.empty()) sc.stream.record_max_s = opt.duration_s > 0 ? opt.duration_s + 5 : 600;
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

void apply_low_latency(LiveOptions& lo, bool block_given, bool smoother_given) {
  if (!block_given) lo.block_frames = kLowLatencyBlockFrames;
  if (!smoother_given) lo.stream.triangle_ms = kLowLatencyTriangleMs;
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
  const auto& model = load_model_or_builtin(opt.model);
  if (opt.model.empty() && !opt.quiet) std::cerr << "live: built-in model\n";
  auto sink = io::make_sink(opt.sink, opt.out, opt.sink_options);
  return run_pipeline(opt, model, &source_for, *sink);
}

const models::Model& load_model_or_builtin(const std::string& path) {
  if (path.empty()) return models::builtin_model();
  static std::vector<std::unique_ptr<models::Model>> loaded;  // kept for the process (CLI: one or two)
  loaded.push_back(std::make_unique<models::Model>(models::load_model(path)));
  if (const auto n = models::model_note(*loaded.back(), path); !n.empty()) std::cerr << "speechface: note: " << n << "\n";
  return *loaded.back();
}

models::ControlsConfig controls_config(const std::string& path, bool disabled) {
  models::ControlsConfig c;
  if (!path.empty()) c = models::parse_controls_config(io::read_text_file(path), path);
  if (disabled) c.enabled = false;
  return c;
}

namespace {

constexpr double kDemoRateHz = 22050;  // espeak-ng's own rate: the pipeline resamples, as for a device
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
  auto samples = io::read_audio(wav, kDemoRateHz);
  std::remove(wav.c_str());
  return samples;
}

std::vector<float> g_demo_samples;
std::unique_ptr<engine::Source> demo_source(const LiveOptions& opt, engine::BlockQueue& q) {
  if (!opt.input.empty() || !opt.device.empty() || opt.backend != "memory") return source_for(opt, q);
  return io::open_memory_source(g_demo_samples, kDemoRateHz, true, opt.block_frames, q, "built-in speech (espeak-ng)");
}
}  // namespace

int run_demo(const DemoOptions& d) {
  LiveOptions opt;
  opt.model = d.model;
  const auto& model = load_model_or_builtin(opt.model);
  std::cerr << "demo: model " << (opt.model.empty() ? "built-in" : opt.model) << " (" << model.codebook.n_codewords() << " codewords, "
            << model.pca.n_components << " PCs, " << model.point_columns.size() / 3 << " points)\n";
  if (d.mic) {
    opt.backend = "portaudio";
    opt.duration_s = d.duration_s > 0 ? d.duration_s : 10;
    std::cerr << "demo: listening on the default microphone for " << opt.duration_s << " s\n";
  } else {
    opt.backend = "memory";
    g_demo_samples = demo_speech(d.text.empty() ? kDemoText : d.text);
    std::cerr << "demo: built-in speech: " << g_demo_samples.size() / kDemoRateHz << " s from espeak-ng, played in real time\n";
  }
  opt.sink = d.sink;
  opt.out = d.out;
  opt.controls_config = d.controls_config;
  opt.sink_options = d.sink_options;
  auto inner = io::make_sink(opt.sink, opt.out, opt.sink_options);
  const auto lips = models::lip_columns(model.point_columns);
  TeeSink tee(inner.get(), lips.upper, lips.lower);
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

int run_serve(ServeOptions opt) {
  const auto colon = opt.listen.rfind(':');
  if (colon == std::string::npos || colon == 0) throw std::invalid_argument("--listen must be host:port, got '" + opt.listen + "'");
  opt.server.host = opt.listen.substr(0, colon);
  if (opt.server.host.size() > 2 && opt.server.host.front() == '[' && opt.server.host.back() == ']')
    opt.server.host = opt.server.host.substr(1, opt.server.host.size() - 2);
  try {
    opt.server.port = std::stoi(opt.listen.substr(colon + 1));
  } catch (const std::exception&) {
    throw std::invalid_argument("--listen " + opt.listen + ": port must be a number");
  }
  if (opt.server.port < 0 || opt.server.port > 65535) throw std::invalid_argument("--listen " + opt.listen + ": port must be 0-65535");
  opt.server.stream.controls = controls_config(opt.controls_config, false);
  opt.server.model_name = opt.model.empty() ? "built-in (stem-pooled)" : opt.model;
  const auto& model = load_model_or_builtin(opt.model);
  install_signals();
  io::Server server(model, opt.server);
  std::cerr << "serve: listening on http://" << opt.listen.substr(0, colon) << ":" << server.port() << "/ (model "
            << opt.server.model_name << ", " << opt.server.threads << " analysis threads, up to " << opt.server.max_streams
            << " streams" << (opt.server.token.empty() ? "" : ", token required") << ")" << std::endl;
  std::cerr << "serve: viewer files from " << server.web_dir() << std::endl;
  std::string origins;
  for (const auto& o : server.accepted_origins()) origins += (origins.empty() ? "" : " ") + o;
  if (origins == "*") std::cerr << "serve: WebSocket upgrades accepted from any origin" << std::endl;
  else std::cerr << "serve: WebSocket upgrades accepted with no Origin (native clients) or from " << origins << std::endl;
  if (std::count(opt.server.allow_origins.begin(), opt.server.allow_origins.end(), "*"))
    std::cerr << "serve: warning: --allow-origin '*': any web page the user visits can open this server's WebSockets" << std::endl;
  if (std::count(opt.server.allow_hosts.begin(), opt.server.allow_hosts.end(), "*"))
    std::cerr << "serve: warning: --allow-host '*': any Host is answered (DNS rebinding is not checked; right behind a proxy that sets Host)"
              << std::endl;
  const bool loopback = opt.server.host == "127.0.0.1" || opt.server.host == "::1" || opt.server.host == "localhost" ||
                        opt.server.host.rfind("127.", 0) == 0;
  if (!loopback && opt.server.token.empty())
    std::cerr << "serve: warning: listening on " << opt.server.host
              << " without --token: anyone who can reach the port can use it" << std::endl;
  server.run(&g_signal);
  std::cerr << "serve: stopped (signal " << g_signal.load() << "), streams drained" << std::endl;
  return 0;
}

}  // namespace speechface::cli
