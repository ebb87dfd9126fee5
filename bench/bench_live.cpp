// Live-engine scale, CPU and memory, measured in one process.
//
//   bench_live scale --streams N [--threads 2] [--seconds 10] [--candidates 256]
//     N streams sharing one model read-only, each an engine::QueuedStream (the C API's: a block
//     queue in front of a Stream), run by --threads worker threads (stream i on worker i mod T, each
//     worker's streams on one weigher scratch): what a game server or a call service builds on the C
//     API. A feeder thread plays real speech into every stream in real time (16 ms blocks per
//     stream, as N microphones or network streams would deliver them). Prints drops,
//     newest-sample-to-emit latency (block fill + compute + queues) and service latency (arrival
//     of the completing block -> emit: compute + queues) p50/p99/max over all streams, CPU, RSS.
//     --full-search: every Eq. 5 distance (WeighterConfig::bounded_search off).
//     --phases P: streams fall into P groups whose blocks arrive P-th of a block period apart.
//     1 (default) = every stream's block in the same instant, the worst case; 16 = independent
//     sources (microphones, calls), whose callbacks are not in step.
//     --rate R: the streams' input rate (default 16000, the model's; 48000: the resampler path, as
//     serve's 48 kHz clients): 16 ms of it a block.
//   bench_live rss --streams N
//     RSS after N idle streams are made (the memory one stream costs).
// Output: one line of key=value pairs, for bench/run.sh.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <atomic>

#include "engine/queued_stream.h"
#include "io/files.h"
#include "models/model.h"

using namespace speechface;

namespace {
class alignas(64) NullSink final : public engine::FrameSink {  // a cache line each: streams of two workers sit side by side
 public:
  void begin(const engine::FrameLayout&) override {}
  bool write(const engine::FaceFrame&) override {
    ++written;
    return true;
  }
  uint64_t written = 0;  // the worker's only
  bool finish() override { return true; }
  std::string error() const override { return ""; }
  std::string description() const override { return "null"; }
};

double rss_mb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

double cpu_s() {
  rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
}

std::string arg(int argc, char** argv, const std::string& name, const std::string& def) {
  for (int i = 1; i + 1 < argc; ++i)
    if (argv[i] == name) return argv[i + 1];
  return def;
}

bool has_flag(int argc, char** argv, const std::string& name) {
  for (int i = 1; i < argc; ++i)
    if (name == argv[i]) return true;
  return false;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_live scale|rss --streams N [--threads T] [--seconds S] [--phases P] [--candidates K] [--full-search] [--model M] [--audio WAV] [--rate R]\n");
    return 2;
  }
  const std::string mode = argv[1];
  const int n_streams = std::stoi(arg(argc, argv, "--streams", "1"));
  const int n_threads = std::stoi(arg(argc, argv, "--threads", "2"));
  const double seconds = std::stod(arg(argc, argv, "--seconds", "10"));
  const int n_phases = std::max(1, std::stoi(arg(argc, argv, "--phases", "1")));
  const std::string model_path = arg(argc, argv, "--model", std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm");
  const std::string audio = arg(argc, argv, "--audio", std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/CXYFNE10.wav");

  const double rss0 = rss_mb();
  const auto model = models::load_model(model_path);
  const double rss_model = rss_mb();
  const int rate_hz = std::stoi(arg(argc, argv, "--rate", "16000"));
  std::vector<float> speech = io::file_exists(audio) ? io::read_audio(audio, rate_hz) : std::vector<float>(3 * rate_hz, 0.01f);

  engine::StreamConfig cfg;
  cfg.weighter.max_candidates = std::stoi(arg(argc, argv, "--candidates", "256"));
  cfg.weighter.bounded_search = !has_flag(argc, argv, "--full-search");
  engine::QueuedStreamConfig qc;
  qc.queue_blocks = 64 * ((rate_hz + 15999) / 16000);  // 1 s of 16 ms blocks
  const auto calibration = models::calibrate_controls(model);  // one per model, shared by every stream
  cfg.calibration = &calibration;
  std::vector<std::unique_ptr<engine::QueuedStream>> streams;
  std::vector<NullSink> sinks(static_cast<size_t>(n_streams));
  std::vector<std::unique_ptr<models::WeighterScratch>> scratch;
  for (int t = 0; t < n_threads; ++t) {
    scratch.push_back(std::make_unique<models::WeighterScratch>());
    scratch.back()->fit(model.codebook, cfg.weighter);
  }
  for (int s = 0; s < n_streams; ++s) {
    streams.push_back(std::make_unique<engine::QueuedStream>(model, cfg, rate_hz, qc));
    streams.back()->direct().share_scratch(scratch[static_cast<size_t>(s % n_threads)].get());
    sinks[static_cast<size_t>(s)].begin(streams.back()->stream().layout());
  }
  const double rss_streams = rss_mb();
  if (mode == "rss") {
    std::printf("mode=rss streams=%d model_codewords=%lld rss_base_mb=%.1f rss_model_mb=%.1f rss_streams_mb=%.1f per_stream_mb=%.2f\n",
                n_streams, static_cast<long long>(model.codebook.n_codewords()), rss0, rss_model, rss_streams,
                (rss_streams - rss_model) / n_streams);
    return 0;
  }

  // The workers: each runs its streams in turn, then sleeps until the soonest can complete a frame.
  std::atomic<bool> stopping{false};
  std::vector<std::thread> workers;
  for (int t = 0; t < n_threads; ++t)
    workers.emplace_back([&, t] {
      for (;;) {
        const bool last = stopping.load(std::memory_order_acquire);
        double wake_s = engine::steady_now_s() + 0.02;
        bool all_done = true;
        for (size_t i = static_cast<size_t>(t); i < streams.size(); i += static_cast<size_t>(n_threads)) {
          while (const engine::FaceFrame* f = streams[i]->next()) sinks[i].write(*f);
          wake_s = std::min(wake_s, streams[i]->input_expected_s());
          all_done &= streams[i]->done();
        }
        if (last && all_done) return;
        const double wait_s = wake_s - engine::steady_now_s();
        engine::sleep_s(wait_s > 0.0005 ? wait_s : 0.0005);
      }
    });
  const uint32_t kBlock = static_cast<uint32_t>(256 * rate_hz / 16000);  // 16 ms
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = cpu_s();
  const int64_t n_ticks = static_cast<int64_t>(seconds * rate_hz / kBlock);
  size_t pos = 0;
  const double kBlockS = static_cast<double>(kBlock) / rate_hz;
  for (int64_t tick = 0; tick < n_ticks; ++tick) {
    if (pos + kBlock > speech.size()) pos = 0;
    for (int g = 0; g < n_phases; ++g) {
      std::this_thread::sleep_until(t0 + std::chrono::duration<double>((tick + 1 + static_cast<double>(g) / n_phases) * kBlockS));
      const double now = engine::steady_now_s();
      for (size_t s = static_cast<size_t>(g); s < streams.size(); s += static_cast<size_t>(n_phases))
        streams[s]->push(speech.data() + pos, kBlock, now);
    }
    pos += kBlock;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = cpu_s() - cpu0;
  const double rss_run = rss_mb();
  for (auto& st : streams) st->end_input();
  stopping = true;
  for (auto& w : workers) w.join();
  uint64_t audio_drops = 0, frame_drops = 0, frames = 0;
  double p50 = 0, p99_max = 0, max_ms = 0, p99_sum = 0, s_p50 = 0, s_p99_max = 0, s_max = 0;
  std::vector<const engine::LatencyHistogram*> all;
  for (size_t i = 0; i < streams.size(); ++i) {
    const auto st = streams[i]->stats();
    audio_drops += st.audio_blocks_dropped;
    frame_drops += st.frames_out - sinks[i].written;  // made but not delivered
    frames += sinks[i].written;
    p50 += st.newest_latency.p50_ms / n_streams;
    p99_sum += st.newest_latency.p99_ms / n_streams;
    p99_max = std::max(p99_max, st.newest_latency.p99_ms);
    max_ms = std::max(max_ms, st.newest_latency.max_ms);
    s_p50 += st.service_latency.p50_ms / n_streams;
    s_p99_max = std::max(s_p99_max, st.service_latency.p99_ms);
    s_max = std::max(s_max, st.service_latency.max_ms);
    all.push_back(&streams[i]->service_histogram());
  }
  const auto service_all = engine::LatencyHistogram::merged(all);
  std::printf("mode=scale rate=%d candidates=%d search=%s phases=%d streams=%d threads=%d seconds=%.1f frames=%llu audio_drops=%llu frame_drops=%llu "
              "latency_p50_ms=%.2f latency_p99_mean_ms=%.2f latency_p99_worst_ms=%.2f latency_max_ms=%.2f "
              "service_p50_ms=%.2f service_p99_all_ms=%.2f service_p99_worst_ms=%.2f service_max_ms=%.2f "
              "cpu_cores=%.3f cpu_per_stream_pct=%.3f rss_mb=%.1f\n",
              rate_hz, cfg.weighter.max_candidates, cfg.weighter.bounded_search ? "bounded" : "full", n_phases, n_streams, n_threads, wall, static_cast<unsigned long long>(frames), static_cast<unsigned long long>(audio_drops),
              static_cast<unsigned long long>(frame_drops), p50, p99_sum, p99_max, max_ms, s_p50, service_all.p99_ms, s_p99_max, s_max, cpu / wall,
              100.0 * cpu / wall / n_streams, rss_run);
  return 0;
}
