// speechface engine: streaming resampling of a live input to the analysis rate (speexdsp's
// resampler, made for real-time streams: fixed latency, no look-ahead beyond its filter). Runs on
// the analysis thread, never on the audio callback; process() does not allocate.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

struct SpeexResamplerState_;

namespace speechface::engine {

class StreamResampler {
 public:
  // Rates in Hz (rounded to integers); max_in_frames bounds one process() call. Throws
  // std::invalid_argument naming the rate outside 1 Hz .. 768 kHz.
  StreamResampler(double in_rate_hz, double out_rate_hz, size_t max_in_frames);
  ~StreamResampler();
  StreamResampler(const StreamResampler&) = delete;
  StreamResampler& operator=(const StreamResampler&) = delete;
  // Returns the number of output samples written to out() (valid until the next call). Output
  // sample k is the input at time k / out_rate (the filter's start-up delay is skipped), so it
  // trails the input by delay_s().
  size_t process(const float* in, size_t n_in) noexcept;
  size_t drain() noexcept;  // end of input: the filter's tail, up to ceil(input samples * out / in) in all
  const float* out() const { return out_.data(); }
  double delay_s() const { return delay_s_; }  // the filter's group delay at the input side (5 ms at 48 kHz)
  // speexdsp 0-10; 8: a 48 kHz utterance's aperture follows its 16 kHz synthesis at r >= 0.99
  // (Cli.LiveAt48kHzFollowsOffline16kHz); lower qualities lose accuracy at the band edge.
  static constexpr int kQuality = 8;

 private:
  SpeexResamplerState_* st_ = nullptr;
  std::vector<float> out_, zeros_;
  double delay_s_ = 0.0;
  int latency_in_ = 0;
  int64_t in_rate_ = 1, out_rate_ = 1, in_total_ = 0, out_total_ = 0;  // samples through process()
};

}  // namespace speechface::engine
