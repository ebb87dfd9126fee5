// `speechface demo`: the built-in model and built-in speech (espeak-ng) through the live engine in
// real time, with SVG plots of the lips and the controls.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "io/files.h"
#include "io/platform.h"
#include "io/playback.h"
#include "io/plot.h"
#include "live.h"

namespace speechface::cli {
namespace {

struct DemoOptions {
  std::string model, out, svg = "out/demo-lips.svg", controls_svg = "out/demo-controls.svg", text, sink = "csv";
  std::string controls_config;
  io::SinkOptions sink_options;
  bool mic = false;
  double duration_s = 0;
};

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

constexpr double kDemoRateHz = 22050;  // espeak-ng's own rate: the pipeline resamples, as for a device
const char* kDemoText =
    "Speech driven face synthesis. My mouth opens for the vowels and closes for the bilabials: "
    "papa, mama, baby, a big bad bear. Five wise fish swim by the pier.";

std::vector<float> demo_speech(const std::string& text) {
  const std::string wav = io::platform::unique_temp_file("speechface-demo", ".wav");
  std::string quoted;
  for (char c : text) quoted += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  const std::string cmd = "espeak-ng -v en-us -s 140 -w '" + wav + "' '" + quoted + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    std::remove(wav.c_str());
    throw std::runtime_error("demo: espeak-ng failed or is not installed (run scripts/ci/setup.sh)");
  }
  auto samples = io::read_audio(wav, kDemoRateHz);
  std::remove(wav.c_str());
  return samples;
}

// The plot's folder, one level, as `mkdir` would (a failure shows when the plot is written).
void make_parent_folder(const std::string& file) {
  std::error_code ec;
  const auto parent = io::platform::native_path(file).parent_path();
  if (!parent.empty()) std::filesystem::create_directory(parent, ec);
}

std::vector<float> g_demo_samples;
std::unique_ptr<engine::Source> demo_source(const LiveOptions& opt, engine::BlockQueue& q) {
  if (!opt.input.empty() || !opt.device.empty() || opt.backend != "memory") return source_for(opt, q);
  return io::open_memory_source(g_demo_samples, kDemoRateHz, true, opt.block_frames, q, "built-in speech (espeak-ng)");
}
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
    make_parent_folder(d.svg);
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
    make_parent_folder(d.controls_svg);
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

}  // namespace

Subcommand add_demo(CLI::App& app) {
  auto f = std::make_shared<DemoOptions>();
  auto* demo = app.add_subcommand("demo", "built-in model + built-in speech through the live pipeline in real time");
  demo->add_flag("--mic", f->mic, "use the default microphone instead of built-in speech");
  demo->add_option("--model", f->model, "model file (default: the built-in model)");
  demo->add_option("--out", f->out, "frames to this file (default stdout)");
  demo->add_option("--sink", f->sink, "csv | jsonl | udp://host:port | osc://host:port | vmc://host[:port]")->capture_default_str();
  demo->add_option("--vmc-names", f->sink_options.vmc_names, "vmc:// name set: vrm0 | vrm1 | arkit")
      ->capture_default_str()->check(CLI::IsMember({"vrm0", "vrm1", "arkit"}));
  demo->add_option("--controls-config", f->controls_config, "JSON: per-control gain, smoothing_ms, rename");
  demo->add_option("--controls-svg", f->controls_svg, "SVG plot of the controls beside the aperture")->capture_default_str();
  demo->add_option("--svg", f->svg, "SVG plot of the lip trajectories")->capture_default_str();
  demo->add_option("--text", f->text, "what the built-in voice says");
  demo->add_option("--duration", f->duration_s, "with --mic: seconds to listen")->capture_default_str();

  return {demo, [f] { return run_demo(*f); }};
}

}  // namespace speechface::cli
