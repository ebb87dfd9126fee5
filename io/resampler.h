// speechface io: streaming resampling (soxr) for device rates other than 16 kHz, run on the
// analysis thread, never on the audio callback.
#pragma once

#include <cstddef>
#include <vector>

struct soxr;

namespace speechface::io {

class StreamResampler {
 public:
  StreamResampler(double in_rate_hz, double out_rate_hz, size_t max_in_frames);
  ~StreamResampler();
  StreamResampler(const StreamResampler&) = delete;
  StreamResampler& operator=(const StreamResampler&) = delete;
  // Returns the number of output samples written to out() (valid until the next call).
  size_t process(const float* in, size_t n_in);
  size_t drain();  // end of input: the resampler's tail
  const float* out() const { return out_.data(); }

 private:
  soxr* soxr_ = nullptr;
  std::vector<float> out_;
};

}  // namespace speechface::io
