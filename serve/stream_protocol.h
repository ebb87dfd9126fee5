// speechface io: the WebSocket stream protocol's messages (docs/PROTOCOL.md): the client's hello,
// its binary audio, its end-of-audio message. Pure functions (no sockets): the server and the fuzz
// target call the same code. Every error names the field and what was expected.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace speechface::io {

struct StreamHello {
  double sample_rate_hz = 0;        // 8000 .. 192000
  enum class Format { kF32le, kS16le } format = Format::kF32le;
  int channels = 1;                 // 1 .. 8, interleaved
  std::string controls = "arkit";   // "arkit" (blendshapes + visemes) | "vrm1" | "vrm0" (visemes) | "none"
  bool low_latency = false;         // the low-latency preset (engine::resolve_preset)
  bool binary_frames = false;       // "frames": "json" (default, a text message a frame) | "binary" (frame_binary.h)
};
inline constexpr double kMinStreamRateHz = 8000, kMaxStreamRateHz = 192000;
inline constexpr int kMaxStreamChannels = 8;

// Throws std::invalid_argument("hello: ...") on anything but a valid hello object.
StreamHello parse_hello(const std::string& text);

// Client text message after the hello: {"end": true} ends the audio; anything else is an error
// (std::invalid_argument).
bool parse_end(const std::string& text);

// Binary audio -> interleaved float samples (s16le scaled by 1/32768; NaN/Inf become 0, samples
// clamped to +-1000 as file input). Throws std::invalid_argument when the byte count is not a
// whole number of frames.
size_t decode_audio(const StreamHello& hello, const uint8_t* bytes, size_t n_bytes, std::vector<float>& interleaved);

}  // namespace speechface::io
