// The native side of bench/browser.py (the engine in the browser, measured in headless Chromium):
//   bench_browser train --rate 48000 --bursts 50 --seed 1 --out DIR
//     DIR/bursts.wav (float32) and DIR/onsets.txt: the burst train of `speechface latency`
//     (io::make_burst_train), one onset a line as a sample index, after "burst_s window_s".
//   bench_browser measure DIR/onsets.txt FRAMES.txt START_S RATE
//     FRAMES.txt: one frame a line, "index emit_s energy_db" in the page's AudioContext seconds;
//     START_S: the context time the train's sample 0 played. The bursts' latencies by the pose-centre
//     rule (io::measure_burst_latency, as `speechface latency`): one line of key=value pairs.
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/files.h"
#include "io/loopback.h"

namespace sf = speechface;

int main(int argc, char** argv) try {
  const std::string mode = argc > 1 ? argv[1] : "";
  auto arg = [&](const char* name, const char* def) {
    for (int i = 2; i + 1 < argc; ++i)
      if (std::string(argv[i]) == name) return std::string(argv[i + 1]);
    return std::string(def);
  };
  constexpr double kWindowS = 0.030;  // the built-in model's analysis window
  if (mode == "train") {
    const int rate = std::stoi(arg("--rate", "48000"));
    const auto t = sf::io::make_burst_train(rate, std::stoi(arg("--bursts", "50")), static_cast<uint32_t>(std::stoul(arg("--seed", "1"))));
    const std::string out = arg("--out", ".");
    sf::io::write_wav(out + "/bursts.wav", t.samples, rate, true);
    std::ofstream on(out + "/onsets.txt");
    on << t.burst_s << " " << kWindowS << "\n";
    for (int64_t s : t.onsets) on << s << "\n";
    std::printf("bursts=%zu rate=%d seconds=%.2f\n", t.onsets.size(), rate, static_cast<double>(t.samples.size()) / rate);
    return 0;
  }
  if (mode == "measure" && argc == 6) {
    std::ifstream on(argv[2]), fr(argv[3]);
    const double start_s = std::stod(argv[4]), rate = std::stod(argv[5]);
    double burst_s = 0, window_s = 0;
    if (!(on >> burst_s >> window_s)) throw std::runtime_error(std::string(argv[2]) + ": no header");
    std::vector<double> onsets;
    for (int64_t s; on >> s;) onsets.push_back(start_s + static_cast<double>(s) / rate);
    std::vector<sf::io::ProbeFrame> frames;
    sf::io::ProbeFrame f;
    while (fr >> f.index >> f.emit_s >> f.energy_db) frames.push_back(f);
    if (frames.empty()) throw std::runtime_error(std::string(argv[3]) + ": no frames");
    const auto r = sf::io::measure_burst_latency(onsets, frames, window_s, burst_s);
    std::printf("bursts=%d detected=%d p50_ms=%.1f p99_ms=%.1f max_ms=%.1f min_ms=%.1f\n", r.bursts, r.detected, r.p50_ms,
                r.p99_ms, r.max_ms, r.min_ms);
    return r.detected == r.bursts ? 0 : 1;
  }
  std::fprintf(stderr, "usage: bench_browser train --rate R --bursts N --seed S --out DIR | measure ONSETS FRAMES START_S RATE\n");
  return 2;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_browser: %s\n", e.what());
  return 1;
}
