// `speechface latency`: how late the mouth moves, measured from outside the engine. A JACK client
// plays tone bursts into the port the engine captures (or, with --device, out of the sound card for
// an acoustic loopback), noting each onset in the JACK clock; the engine runs its normal live path;
// each burst's latency is the emit time of the first frame whose pose has reached the onset, minus the
// onset (io/loopback.h). Prints p50 / p99 / max beside the engine's own budget.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "commands.h"
#include "engine/session.h"
#include "io/loopback.h"
#include "io/plot.h"
#include "live.h"

namespace speechface::cli {
namespace {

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

// Keeps what the measurement needs of every frame (sink thread; reserved up front).
class ProbeSink final : public engine::FrameSink {
 public:
  explicit ProbeSink(size_t reserve) { frames.reserve(reserve); }
  void begin(const engine::FrameLayout&) override {}
  bool write(const engine::FaceFrame& f) override {
    frames.push_back({f.index, f.emit_time_s, f.energy_db});
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "latency probe"; }
  std::vector<io::ProbeFrame> frames;
};

std::string ms(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

int run_latency(const LatencyOptions& o) {
  if (o.bursts < 1 || o.bursts > 10000) throw std::invalid_argument("--bursts must be in 1..10000");
  std::unique_ptr<io::JackDummyServer> server;  // outlives every client below
  if (o.jack_dummy) server = std::make_unique<io::JackDummyServer>(o.rate_hz ? o.rate_hz : 48000, o.period_frames);
  const int rate = io::jack_server_rate_hz();
  if (o.rate_hz && o.rate_hz != rate)
    throw std::runtime_error("the running JACK server is at " + std::to_string(rate) + " Hz, not --rate " + std::to_string(o.rate_hz) +
                             " (use --jack-dummy to start one at that rate)");
  const std::string client = "speechface-bursts";
  std::vector<std::string> speaker;  // --device: bursts go out of the sound card (acoustic loopback)
  if (!o.device.empty()) {
    speaker = io::jack_physical_playback_ports();
    if (speaker.empty()) throw std::runtime_error("jack: --device given but the server has no physical playback port for the bursts");
  }
  io::JackBurstPlayer player(client, io::make_burst_train(rate, o.bursts, o.seed), speaker);

  const auto& model_loaded = load_model_or_builtin(o.model);
  LiveOptions lo;
  lo.backend = o.backend;
  lo.device = o.device.empty() ? client : o.device;
  lo.rate_hz = rate;
  if (o.block_frames) lo.block_frames = o.block_frames;
  if (o.low_latency) apply_low_latency(lo, o.block_frames != 0);
  const auto preset = cli_preset(model_loaded, lo.stream, lo.low_latency, o.model);
  const models::Model& model = *preset.model;
  engine::SessionConfig sc;
  sc.stream = preset.config;
  sc.device = true;
  const double train_s = static_cast<double>(player.train().samples.size()) / rate;
  ProbeSink sink(static_cast<size_t>((train_s + 30) * 60));
  engine::LiveSession session(model, sc, [&](engine::BlockQueue& q) { return source_for(lo, q); }, sink);
  if (!o.json) {
    std::cerr << "latency: " << session.describe() << "; JACK period " << player.period_frames() << " frames at " << rate << " Hz\n";
    std::cerr << "latency: budget " << session.budget().text() << "\n";
    std::cerr << "latency: " << o.bursts << " bursts over " << ms(train_s) << " s ...\n";
  }
  std::atomic<int> stop{0};
  engine::SessionOutcome outcome;
  std::thread runner([&] { outcome = session.run(&stop); });
  const auto t0 = std::chrono::steady_clock::now();
  const auto since_s = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::string failure;
  while (!player.connected() && since_s() < 10) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (!player.connected()) failure = "the engine never connected to " + player.port_name();
  else {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the pipeline settles on silence
    player.arm();
    while (!player.done() && since_s() < train_s + 20) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!player.done()) failure = "the burst player stalled (JACK server gone?)";
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  stop = 1;
  runner.join();
  if (!outcome.error.empty()) failure = outcome.error;
  if (!failure.empty()) throw std::runtime_error("latency: " + failure);

  const auto report = io::measure_burst_latency(player.onset_times_s(), sink.frames, model.analysis.window_ms / 1000.0, player.train().burst_s);
  const double budget_ms = 1000.0 * session.budget().total_s();
  const auto& st = outcome.stats;
  if (!o.svg.empty()) {
    char title[256];
    std::snprintf(title, sizeof title, "speechface latency: %s, JACK %d Hz / %d frames%s (p50 %.1f, p99 %.1f ms)", o.backend.c_str(), rate,
                  player.period_frames(), o.low_latency ? ", --low-latency" : "", report.p50_ms, report.p99_ms);
    io::write_svg_histogram(o.svg, title, "burst onset -> mouth frame emitted (ms)", report.latency_ms, 2.0,
                            {{"budget " + ms(budget_ms) + " ms", "#c03030", budget_ms}, {"p99 " + ms(report.p99_ms) + " ms", "#208040", report.p99_ms}});
  }
  if (o.json) {
    nlohmann::json j = {{"bursts", report.bursts},
                        {"detected", report.detected},
                        {"p50_ms", report.p50_ms},
                        {"p99_ms", report.p99_ms},
                        {"max_ms", report.max_ms},
                        {"min_ms", report.min_ms},
                        {"budget_ms", budget_ms},
                        {"capture_stamps", session.capture_stamps()},
                        {"backend", o.backend},
                        {"rate_hz", rate},
                        {"period_frames", player.period_frames()},
                        {"block_frames", lo.block_frames},
                        {"low_latency", o.low_latency},
                        {"engine_p99_ms", st.latency.p99_ms},
                        {"xruns_jack", player.xruns()},
                        {"xruns_device", st.xruns},
                        {"audio_blocks_dropped", st.audio_blocks_dropped},
                        {"latencies_ms", report.latency_ms}};
    std::cout << j.dump() << "\n";
  } else {
    std::printf("latency: %d bursts, %d detected; onset -> mouth frame p50 %s ms, p99 %s ms, max %s ms (min %s ms)\n", report.bursts,
                report.detected, ms(report.p50_ms).c_str(), ms(report.p99_ms).c_str(), ms(report.max_ms).c_str(), ms(report.min_ms).c_str());
    std::printf("latency: budget %s ms; the engine's own capture-to-emit p99 %s ms; capture stamps: %s; xruns: JACK %llu, device %llu\n",
                ms(budget_ms).c_str(), ms(st.latency.p99_ms).c_str(), session.capture_stamps().c_str(),
                static_cast<unsigned long long>(player.xruns()), static_cast<unsigned long long>(st.xruns));
  }
  if (report.detected < report.bursts)
    std::cerr << "latency: warning: " << report.bursts - report.detected << " bursts never showed in the frames\n";
  return report.detected > 0 ? 0 : 3;
}

}  // namespace

Subcommand add_latency(CLI::App& app) {
  auto f = std::make_shared<LatencyOptions>();
  auto* latency = app.add_subcommand("latency", "how late the mouth moves, measured from outside: tone bursts through JACK into the live engine");
  latency->add_flag("--jack-dummy", f->jack_dummy, "start a JACK dummy server of our own at --rate / --period (and stop it after)");
  latency->add_option("--rate", f->rate_hz, "--jack-dummy: its rate (default 48000); else checked against the running server")
      ->check(CLI::IsMember({16000, 22050, 32000, 44100, 48000, 96000}));
  latency->add_option("--period", f->period_frames, "--jack-dummy: JACK period in frames")->capture_default_str()->check(CLI::Range(16, 4096));
  latency->add_option("--backend", f->backend, "portaudio | rtaudio")->capture_default_str()->check(CLI::IsMember({"portaudio", "rtaudio"}));
  latency->add_option("--device", f->device, "capture this device and play the bursts out of the sound card (acoustic loopback)");
  latency->add_option("--bursts", f->bursts, "tone bursts, at random intervals of 0.4-0.8 s")->capture_default_str()->check(CLI::Range(1, 10000));
  latency->add_option("--block", f->block_frames, "device buffer in frames (default: live's, 256; 64 with --low-latency)")->check(CLI::Range(16, 8192));
  latency->add_flag("--low-latency", f->low_latency, "live's --low-latency setting");
  latency->add_option("--model", f->model, "model file (default: the built-in model)");
  latency->add_option("--svg", f->svg, "also write the latencies as an SVG histogram");
  latency->add_option("--seed", f->seed, "burst intervals' random seed")->capture_default_str();
  latency->add_flag("--json", f->json, "one JSON object: bursts, detected, p50_ms, p99_ms, max_ms, budget_ms, capture_stamps, ...");

  return {latency, [f] { return run_latency(*f); }};
}

}  // namespace speechface::cli
