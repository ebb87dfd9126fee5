// speechface io: audio sources. Real devices through PortAudio or RtAudio, and a file source
// (libsndfile + soxr) paced in real time or as fast as the consumer takes it.
//
// Device callbacks only copy into the BlockQueue (no allocation, lock, log or exception); stream
// buffers, tokens and scratch are made in open(). Device rate is whatever the device runs at: the
// consumer resamples off the audio thread.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "audio_block.h"

namespace speechface::io {

enum class Backend { kPortAudio, kRtAudio };
Backend parse_backend(const std::string& name);  // "portaudio" | "rtaudio"; throws

struct DeviceInfo {
  int index = -1;
  std::string name, host_api;
  int max_input_channels = 0;
  double default_rate_hz = 0;
};
std::vector<DeviceInfo> list_devices(Backend backend);

struct CaptureConfig {
  Backend backend = Backend::kPortAudio;
  std::string device;       // name (substring match) or index; "" = default input
  double rate_hz = 0;       // 0 = the device's default rate
  int block_frames = 256;   // device buffer
};

class Source {
 public:
  virtual ~Source() = default;
  virtual void start() = 0;
  virtual void stop() noexcept = 0;   // idempotent; streams closed, threads joined
  virtual double rate_hz() const = 0;
  virtual double buffer_latency_s() const = 0;  // device buffer + reported input latency
  virtual bool finished() const = 0;            // file source reached its end
  // Non-empty when the device failed (vanished, stopped delivering); safe to poll.
  virtual std::string error() const = 0;
  virtual std::string description() const = 0;
  // After a device failure: stop() must not call into the backend (PortAudio and RtAudio can block
  // forever closing a stream whose JACK server died). The process is expected to exit soon after.
  virtual void abandon() noexcept {}
};

// Opens a capture device; throws std::runtime_error naming the backend and device on failure.
std::unique_ptr<Source> open_capture(const CaptureConfig& config, BlockQueue& queue);

// File source: decodes and resamples to rate_hz up front; realtime = paced by the clock (blocks
// dropped when the queue is full, as a device would), else as fast as possible without dropping.
// max_s > 0 keeps only the first max_s seconds of audio.
std::unique_ptr<Source> open_file_source(const std::string& path, double rate_hz, bool realtime, int block_frames,
                                         BlockQueue& queue, double max_s = 0.0);
// Same, from samples already in memory (built-in speech).
std::unique_ptr<Source> open_memory_source(std::vector<float> samples, double rate_hz, bool realtime,
                                           int block_frames, BlockQueue& queue, std::string name);

}  // namespace speechface::io
