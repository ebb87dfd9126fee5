// speechface engine: streaming resampling of a live input to the analysis rate. A microphone's rate
// above it (48, 44.1, 32, 96 kHz ...) goes through dsp::Decimator, made for the analysis band (the
// same filter offline reading uses, so live equals offline); any other rate through speexdsp's
// resampler (quality 8). Fixed latency, no look-ahead beyond the filter. Runs on the analysis thread,
// never on the audio callback; process() does not allocate.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "dsp/decimator.h"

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
  double delay_s() const { return delay_s_; }  // the filter's group delay at the input side (1.6 ms at 48 kHz)
  bool decimates() const { return decimator_ != nullptr; }  // dsp::Decimator, not speexdsp
  // speexdsp 0-10, for rates the decimator does not take (8 kHz, 22.05 kHz ...); 8: lower qualities
  // lost accuracy at the band edge (quality 5: -48 dB against soxr, 0.08 aperture r at 48 kHz).
  static constexpr int kQuality = 8;

 private:
  std::unique_ptr<dsp::Decimator> decimator_;
  SpeexResamplerState_* st_ = nullptr;
  std::vector<float> out_, zeros_;
  double delay_s_ = 0.0;
  int latency_in_ = 0;
  int64_t in_rate_ = 1, out_rate_ = 1, in_total_ = 0, out_total_ = 0;  // samples through process()
};

}  // namespace speechface::engine
