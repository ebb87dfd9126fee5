// speechface engine: what the real-time path shares (the block size, the clock, the sleep, the test
// probe of real-time sections, the channel mix), without the queue: the core (stream.h) needs these
// and nothing of the hand-off between threads.
#pragma once

#include <cstddef>
#include <cstring>

namespace speechface::engine {

inline constexpr int kMaxBlockFrames = 512;  // samples a stream takes at once (the resampler's block)

// Interleaved channels to mono (their mean); out may be in itself (each frame is read before written).
inline void mix_to_mono(const float* in, size_t n_frames, int n_channels, float* out) noexcept {
  if (n_channels == 1) {
    if (out != in) std::memcpy(out, in, n_frames * sizeof(float));
    return;
  }
  const float g = 1.0f / static_cast<float>(n_channels);
  for (size_t i = 0; i < n_frames; ++i) {
    float acc = 0.0f;
    for (int c = 0; c < n_channels; ++c) acc += in[i * static_cast<size_t>(n_channels) + static_cast<size_t>(c)];
    out[i] = acc * g;
  }
}

double steady_now_s() noexcept;  // CLOCK_MONOTONIC seconds (vDSO, no syscall on Linux x86-64)
// Sleeps at least `seconds` (<= 0: yields), to within tens of microseconds where the OS can: Linux's
// nanosleep (hrtimers); on Windows a high-resolution waitable timer (Windows 10 1803 and later),
// else Sleep rounded up to whole milliseconds. Never a sleep of 0 for a wait asked for: mingw's
// nanosleep truncates below 1 ms to Sleep(0), which made every idle thread spin.
void sleep_s(double seconds) noexcept;

// A test's probe, injected where a queue or a stream is made (StreamConfig::rt_probe): called with
// true on entry to and false on exit from every real-time section (BlockQueue::push, a stream's
// block and frame), on the thread running it. Null in production: nothing is called.
using RtProbe = void (*)(bool entering);
struct RtSection {
  explicit RtSection(RtProbe p) noexcept : probe(p) { if (probe) probe(true); }
  ~RtSection() { if (probe) probe(false); }
  RtSection(const RtSection&) = delete;
  RtSection& operator=(const RtSection&) = delete;
  RtProbe probe;
};

}  // namespace speechface::engine
