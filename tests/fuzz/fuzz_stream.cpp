// The WebSocket stream protocol: the hello parser and the audio message path. The input is a hello
// text, a newline, then one binary audio message. A valid hello must satisfy its documented ranges;
// audio either decodes to finite samples within +-1000, one frame per channel group, or is rejected
// for its byte count; a text message after the hello is either exactly {"end": true} or an error.
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_common.h"
#include "serve/stream_protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const uint8_t* nl = static_cast<const uint8_t*>(std::memchr(data, '\n', size));
  const size_t text_n = nl ? static_cast<size_t>(nl - data) : size;
  const std::string text(reinterpret_cast<const char*>(data), text_n);
  const uint8_t* audio = nl ? nl + 1 : data + size;
  const size_t audio_n = static_cast<size_t>(data + size - audio);
  using speechface::io::StreamHello;
  try {
    const StreamHello h = speechface::io::parse_hello(text);
    FUZZ_CHECK(h.sample_rate_hz >= 8000 && h.sample_rate_hz <= 192000);
    FUZZ_CHECK(h.channels >= 1 && h.channels <= 8);
    FUZZ_CHECK(h.controls == "arkit" || h.controls == "vrm0" || h.controls == "vrm1" || h.controls == "none");
    std::vector<float> x;
    try {
      const size_t frames = speechface::io::decode_audio(h, audio, audio_n, x);
      FUZZ_CHECK(x.size() == frames * static_cast<size_t>(h.channels));
      for (float v : x) FUZZ_CHECK(std::isfinite(v) && std::fabs(v) <= 1000.0f);
    } catch (const std::invalid_argument& e) {
      FUZZ_CHECK(std::string(e.what()).find("not a whole number") != std::string::npos);
    }
  } catch (const std::invalid_argument& e) {
    FUZZ_CHECK(std::string(e.what()).rfind("hello: ", 0) == 0);
  }
  try {
    FUZZ_CHECK(speechface::io::parse_end(text));
  } catch (const std::invalid_argument& e) {
    FUZZ_CHECK(std::string(e.what()).find("expected binary audio") != std::string::npos);
  }
  return 0;
}
