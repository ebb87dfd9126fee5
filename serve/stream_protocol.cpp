#include "stream_protocol.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace speechface::io {

StreamHello parse_hello(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception&) {
    throw std::invalid_argument("hello: not valid JSON (expected {\"sample_rate\": 48000, \"format\": \"f32le\", ...})");
  }
  if (!j.is_object()) throw std::invalid_argument("hello: expected a JSON object");
  StreamHello h;
  for (const auto& [key, v] : j.items()) {
    if (key == "sample_rate") {
      if (!v.is_number()) throw std::invalid_argument("hello: sample_rate must be a number (Hz)");
      h.sample_rate_hz = v.get<double>();
    } else if (key == "format") {
      const std::string f = v.is_string() ? v.get<std::string>() : "";
      if (f == "f32le") h.format = StreamHello::Format::kF32le;
      else if (f == "s16le") h.format = StreamHello::Format::kS16le;
      else throw std::invalid_argument("hello: format must be \"f32le\" or \"s16le\"");
    } else if (key == "channels") {
      if (!v.is_number_integer()) throw std::invalid_argument("hello: channels must be an integer");
      h.channels = v.get<int>();
    } else if (key == "controls") {
      h.controls = v.is_string() ? v.get<std::string>() : "";
      if (h.controls != "arkit" && h.controls != "vrm0" && h.controls != "vrm1" && h.controls != "none")
        throw std::invalid_argument("hello: controls must be \"arkit\", \"vrm0\", \"vrm1\" or \"none\"");
    } else if (key == "low_latency") {
      if (!v.is_boolean()) throw std::invalid_argument("hello: low_latency must be true or false");
      h.low_latency = v.get<bool>();
    } else if (key == "frames") {
      const std::string f = v.is_string() ? v.get<std::string>() : "";
      if (f != "json" && f != "binary") throw std::invalid_argument("hello: frames must be \"json\" or \"binary\"");
      h.binary_frames = f == "binary";
    } else {
      throw std::invalid_argument("hello: unknown field '" + key.substr(0, 64) + "'");
    }
  }
  if (!j.contains("sample_rate")) throw std::invalid_argument("hello: sample_rate is required");
  if (!(h.sample_rate_hz >= kMinStreamRateHz && h.sample_rate_hz <= kMaxStreamRateHz))
    throw std::invalid_argument("hello: sample_rate " + std::to_string(h.sample_rate_hz) + " outside 8000..192000 Hz");
  if (h.channels < 1 || h.channels > kMaxStreamChannels) throw std::invalid_argument("hello: channels must be 1..8");
  return h;
}

bool parse_end(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception&) {
    throw std::invalid_argument("expected binary audio (or {\"end\": true}), got a text message");
  }
  if (j.is_object() && j.size() == 1 && j.contains("end") && j["end"] == true) return true;
  throw std::invalid_argument("expected binary audio (or {\"end\": true}), got a text message");
}

size_t decode_audio(const StreamHello& h, const uint8_t* bytes, size_t n_bytes, std::vector<float>& out) {
  const size_t width = h.format == StreamHello::Format::kF32le ? 4 : 2;
  const size_t frame_bytes = width * static_cast<size_t>(h.channels);
  if (n_bytes % frame_bytes)
    throw std::invalid_argument("audio message of " + std::to_string(n_bytes) + " bytes is not a whole number of " +
                                std::to_string(frame_bytes) + "-byte frames (" + (width == 4 ? "f32le" : "s16le") + " x " +
                                std::to_string(h.channels) + " channels)");
  const size_t n = n_bytes / width;
  out.resize(n);
  for (size_t i = 0; i < n; ++i) {
    float v;
    if (width == 4) {
      uint32_t u = static_cast<uint32_t>(bytes[4 * i]) | static_cast<uint32_t>(bytes[4 * i + 1]) << 8 |
                   static_cast<uint32_t>(bytes[4 * i + 2]) << 16 | static_cast<uint32_t>(bytes[4 * i + 3]) << 24;
      std::memcpy(&v, &u, 4);
      if (!std::isfinite(v)) v = 0.0f;
      v = std::clamp(v, -1000.0f, 1000.0f);
    } else {
      const int16_t s = static_cast<int16_t>(static_cast<uint16_t>(bytes[2 * i]) | static_cast<uint16_t>(bytes[2 * i + 1]) << 8);
      v = static_cast<float>(s) / 32768.0f;
    }
    out[i] = v;
  }
  return n / static_cast<size_t>(h.channels);
}

}  // namespace speechface::io
