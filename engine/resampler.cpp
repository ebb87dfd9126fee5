#include "resampler.h"

#include <speex/speex_resampler.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace speechface::engine {

StreamResampler::StreamResampler(double in_rate_hz, double out_rate_hz, size_t max_in_frames) {
  for (double r : {in_rate_hz, out_rate_hz})
    if (!(r >= 1.0 && r <= 768000.0)) throw std::invalid_argument("resampler: rate " + std::to_string(r) + " Hz outside 1 Hz .. 768 kHz");
  const auto in = static_cast<spx_uint32_t>(std::lround(in_rate_hz)), out = static_cast<spx_uint32_t>(std::lround(out_rate_hz));
  in_rate_ = in;
  out_rate_ = out;
  if (dsp::Decimator::supports(static_cast<int>(in), static_cast<int>(out))) {
    decimator_ = std::make_unique<dsp::Decimator>(static_cast<int>(in), static_cast<int>(out), max_in_frames);
    delay_s_ = decimator_->delay_s();
    out_.resize(decimator_->max_out(max_in_frames));
    return;
  }
  int err = 0;
  st_ = speex_resampler_init(1, in, out, kQuality, &err);
  if (!st_ || err != RESAMPLER_ERR_SUCCESS)
    throw std::runtime_error(std::string("resampler: ") + speex_resampler_strerror(err));
  auto* st = st_;
  speex_resampler_skip_zeros(st);
  latency_in_ = speex_resampler_get_input_latency(st);
  delay_s_ = latency_in_ / static_cast<double>(in);
  out_.resize(static_cast<size_t>(std::ceil((max_in_frames + latency_in_) * static_cast<double>(out) / in)) + 16);
  zeros_.assign(static_cast<size_t>(latency_in_) + 1, 0.0f);
}

StreamResampler::~StreamResampler() {
  if (st_) speex_resampler_destroy(st_);
}

size_t StreamResampler::process(const float* in, size_t n_in) noexcept {
  if (decimator_) return decimator_->process(in, n_in, out_.data());
  auto* st = st_;
  size_t done = 0, used = 0;
  while (used < n_in && done < out_.size()) {
    spx_uint32_t n = static_cast<spx_uint32_t>(n_in - used), m = static_cast<spx_uint32_t>(out_.size() - done);
    speex_resampler_process_float(st, 0, in + used, &n, out_.data() + done, &m);
    if (n == 0 && m == 0) break;
    used += n;
    done += m;
  }
  for (size_t i = 0; i < done; ++i)
    if (!std::isfinite(out_[i])) out_[i] = 0.0f;
  in_total_ += static_cast<int64_t>(used);
  out_total_ += static_cast<int64_t>(done);
  return done;
}

size_t StreamResampler::drain() noexcept {
  if (decimator_) return decimator_->drain(out_.data());
  // The filter's tail, up to the input's own duration: output samples k with k / out_rate inside the
  // input, ceil(n_in * out / in) in all (what an offline resampler of the whole input gives).
  const int64_t in_total = in_total_;
  const int64_t want = (in_total * out_rate_ + in_rate_ - 1) / in_rate_;
  const size_t n = process(zeros_.data(), zeros_.size());
  return static_cast<size_t>(std::clamp<int64_t>(want - (out_total_ - static_cast<int64_t>(n)), 0, static_cast<int64_t>(n)));
}

}  // namespace speechface::engine
