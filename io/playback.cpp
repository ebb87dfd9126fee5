#include "playback.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "files.h"

namespace speechface::io {
using engine::BlockQueue;
using engine::kMaxBlockFrames;
using engine::Source;
using engine::steady_now_s;
namespace {

class MemorySource final : public Source {
 public:
  MemorySource(std::vector<float> samples, double rate, bool realtime, int block, BlockQueue& queue, std::string name)
      : samples_(std::move(samples)), rate_(rate), realtime_(realtime), block_(std::min(block, kMaxBlockFrames)),
        queue_(queue), name_(std::move(name)) {}
  ~MemorySource() override { stop(); }
  void start() override {
    running_ = true;
    thread_ = std::thread([this] { run(); });
  }
  void stop() noexcept override {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  double rate_hz() const override { return rate_; }
  double buffer_latency_s() const override { return realtime_ ? block_ / rate_ : 0.0; }
  bool finished() const override { return finished_.load(); }
  std::string error() const override { return ""; }
  std::string description() const override {
    return "file: " + name_ + (realtime_ ? " (paced in real time)" : " (as fast as possible)");
  }

 private:
  void run() {
    const auto t0 = std::chrono::steady_clock::now();
    size_t pos = 0;
    while (running_ && pos < samples_.size()) {
      const uint32_t n = static_cast<uint32_t>(std::min<size_t>(block_, samples_.size() - pos));
      if (realtime_) {
        engine::sleep_s(std::chrono::duration<double>(t0 + std::chrono::duration<double>((pos + n) / rate_) - std::chrono::steady_clock::now()).count());
      } else {
        while (running_ && queue_.size_approx() + 2 >= queue_.capacity()) engine::sleep_s(100e-6);
      }
      queue_.push(samples_.data() + pos, n, 1, steady_now_s());
      pos += n;
    }
    finished_ = true;
  }
  std::vector<float> samples_;
  double rate_;
  bool realtime_;
  int block_;
  BlockQueue& queue_;
  std::string name_;
  std::atomic<bool> running_{false}, finished_{false};
  std::thread thread_;
};

}  // namespace

std::unique_ptr<Source> open_memory_source(std::vector<float> samples, double rate_hz, bool realtime, int block_frames,
                                           BlockQueue& queue, std::string name) {
  return std::make_unique<MemorySource>(std::move(samples), rate_hz, realtime, block_frames, queue, std::move(name));
}

std::unique_ptr<Source> open_file_source(const std::string& path, bool realtime, int block_frames, BlockQueue& queue,
                                         double max_s) {
  AudioInfo info;
  auto samples = read_audio(path, 0, &info);  // the file's own rate: the pipeline resamples, as for a device
  const double rate_hz = info.source_rate_hz;
  if (max_s > 0) samples.resize(std::min(samples.size(), static_cast<size_t>(std::llround(max_s * rate_hz))));
  return open_memory_source(std::move(samples), rate_hz, realtime, block_frames, queue, path);
}

}  // namespace speechface::io
