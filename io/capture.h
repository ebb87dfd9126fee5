// speechface io: capture devices through PortAudio or RtAudio (engine::Source implementations).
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

#include "engine/queue.h"
#include "engine/source.h"

namespace speechface::io {

using engine::BlockQueue;
using engine::Source;

enum class Backend { kPortAudio, kRtAudio };
Backend parse_backend(const std::string& name);  // "portaudio" | "rtaudio"; throws

struct DeviceInfo {
  int index = -1;
  std::string name, host_api;
  int max_input_channels = 0;
  double default_rate_hz = 0;
};
std::vector<DeviceInfo> list_devices(Backend backend);
// The host APIs the backend was built with and found ("Windows WASAPI (2 devices)", "ALSA", ...).
std::vector<std::string> host_apis(Backend backend);

struct CaptureConfig {
  Backend backend = Backend::kPortAudio;
  std::string device;       // "name (host API)" as listed, a name, a part of either, or an index; "" = default input
  double rate_hz = 0;       // 0 = the device's default rate
  int block_frames = 256;   // device buffer
};

// Opens a capture device; throws std::runtime_error naming the backend and device on failure.
std::unique_ptr<Source> open_capture(const CaptureConfig& config, BlockQueue& queue);

}  // namespace speechface::io
