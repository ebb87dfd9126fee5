#include "resampler.h"

#include <soxr.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace speechface::io {

StreamResampler::StreamResampler(double in_rate_hz, double out_rate_hz, size_t max_in_frames) {
  soxr_error_t err = nullptr;
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);
  soxr_ = soxr_create(in_rate_hz, out_rate_hz, 1, &err, &io, &q, nullptr);
  if (err || !soxr_) throw std::runtime_error(std::string("soxr: ") + (err ? err : "cannot create resampler"));
  out_.resize(static_cast<size_t>(std::ceil(max_in_frames * out_rate_hz / in_rate_hz)) + 1024);
}

StreamResampler::~StreamResampler() {
  if (soxr_) soxr_delete(soxr_);
}

size_t StreamResampler::process(const float* in, size_t n_in) {
  size_t used = 0, done = 0;
  soxr_process(soxr_, in, n_in, &used, out_.data(), out_.size(), &done);
  return done;
}

size_t StreamResampler::drain() {
  size_t done = 0;
  soxr_process(soxr_, nullptr, 0, nullptr, out_.data(), out_.size(), &done);
  return done;
}

}  // namespace speechface::io
