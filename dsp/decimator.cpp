#include "decimator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

#include "kernels.h"

namespace speechface::dsp {

struct Decimator::Table {
  int taps = 0, stride = 0;
  std::vector<float> coef;  // phases x stride
};

namespace {

double bessel_i0(double x) {  // the power series; converges fast for the window's arguments (<= 8)
  double sum = 1, term = 1;
  for (int k = 1; k < 64 && term > 1e-17 * sum; ++k) {
    term *= (x / (2 * k)) * (x / (2 * k));
    sum += term;
  }
  return sum;
}

// Four floats as one value (SSE on x86-64, SIMD128 in wasm, NEON on ARM); the loads are memcpy'd so
// that neither input nor table needs aligning.
typedef float F4 __attribute__((vector_size(16)));
inline F4 load4(const float* p) {
  F4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Sum of c[j] * x[j] over stride (a multiple of 8) floats: two accumulators of four lanes.
inline float dot(const float* c, const float* x, int stride) {
  F4 a = {0, 0, 0, 0}, b = {0, 0, 0, 0};
  for (int j = 0; j < stride; j += 8) {
    a += load4(c + j) * load4(x + j);
    b += load4(c + j + 4) * load4(x + j + 4);
  }
  a += b;
  return (a[0] + a[2]) + (a[1] + a[3]);
}

}  // namespace

bool Decimator::supports(int in_rate_hz, int out_rate_hz) noexcept {
  if (in_rate_hz < 1 || out_rate_hz < 1 || in_rate_hz <= out_rate_hz || in_rate_hz > 768000) return false;
  return out_rate_hz / std::gcd(in_rate_hz, out_rate_hz) <= kMaxPhases;
}

std::shared_ptr<const Decimator::Table> Decimator::table_for(int l, int m, int in_rate_hz, int out_rate_hz) {
  static std::mutex mu;
  static std::map<std::pair<int, int>, std::weak_ptr<const Table>> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto& slot = cache[{in_rate_hz, out_rate_hz}];
  if (auto t = slot.lock()) return t;
  // Kaiser's design rule: taps = (A - 7.95) / (14.36 df) + 1, df the transition over the input rate;
  // even, so that the taps sit K/2 - 1 before and K/2 after the output's instant.
  const double df = (kStopFraction - kPassFraction) * out_rate_hz / in_rate_hz;
  int k = static_cast<int>(std::ceil((kStopbandDb - 7.95) / (14.36 * df) + 1));
  k += k & 1;
  const double beta = 0.1102 * (kStopbandDb - 8.7), i0_beta = bessel_i0(beta);
  const double band = static_cast<double>(l) / m;  // cutoff at the output's Nyquist, over the input's
  auto t = std::make_shared<Table>();
  t->taps = k;
  t->stride = (k + 7) / 8 * 8;
  t->coef.assign(static_cast<size_t>(l) * t->stride, 0.0f);
  std::vector<double> h(static_cast<size_t>(k));
  for (int phase = 0; phase < l; ++phase) {
    double sum = 0;
    for (int j = 0; j < k; ++j) {
      // Tap j weighs input i_k - K/2 + 1 + j, at t input samples before the output's instant.
      const double tt = static_cast<double>(phase) / l + k / 2 - 1 - j;
      const double x = band * tt, r = 2.0 * tt / k;
      const double sinc = x == 0 ? 1.0 : std::sin(kPi * x) / (kPi * x);
      h[static_cast<size_t>(j)] = band * sinc * (std::abs(r) >= 1 ? 0.0 : bessel_i0(beta * std::sqrt(1 - r * r)) / i0_beta);
      sum += h[static_cast<size_t>(j)];
    }
    for (int j = 0; j < k; ++j) t->coef[static_cast<size_t>(phase) * t->stride + j] = static_cast<float>(h[static_cast<size_t>(j)] / sum);
  }
  slot = t;
  return t;
}

Decimator::Decimator(int in_rate_hz, int out_rate_hz, size_t max_in) {
  if (!supports(in_rate_hz, out_rate_hz))
    throw std::invalid_argument("decimator: " + std::to_string(in_rate_hz) + " Hz to " + std::to_string(out_rate_hz) +
                                " Hz is not a ratio it is made for (in > out, at most " + std::to_string(kMaxPhases) + " phases)");
  const int g = std::gcd(in_rate_hz, out_rate_hz);
  l_ = out_rate_hz / g;
  m_ = in_rate_hz / g;
  in_rate_hz_ = in_rate_hz;
  table_ = table_for(l_, m_, in_rate_hz, out_rate_hz);
  coef_ = table_->coef.data();
  taps_ = table_->taps;
  stride_ = table_->stride;
  // Zeros before the first input, as offline; room for a call's inputs and a phase's padding.
  buf_.assign(static_cast<size_t>(taps_ + stride_) + std::max<size_t>(max_in, static_cast<size_t>(taps_)), 0.0f);
  base_ = -(taps_ / 2 - 1);
  fill_ = taps_ / 2 - 1;
}

size_t Decimator::max_out(size_t n_in) const noexcept {
  return static_cast<size_t>((static_cast<int64_t>(n_in) + taps_) * l_ / m_) + 2;
}

size_t Decimator::run(float* out) noexcept {
  size_t n = 0;
  for (;;) {
    const int64_t km = next_k_ * m_, i_k = km / l_;
    if (i_k + taps_ / 2 >= base_ + fill_) break;  // its last tap has not arrived
    const int phase = static_cast<int>(km % l_);
    out[n++] = dot(coef_ + static_cast<size_t>(phase) * stride_, buf_.data() + (i_k - taps_ / 2 + 1 - base_), stride_);
    ++next_k_;
  }
  // Keep what the next output reads from its first tap on.
  const int64_t first = (next_k_ * m_) / l_ - taps_ / 2 + 1, drop = std::clamp<int64_t>(first - base_, 0, fill_);
  if (drop > 0) {
    std::memmove(buf_.data(), buf_.data() + drop, static_cast<size_t>(fill_ - drop) * sizeof(float));
    base_ += drop;
    fill_ -= drop;
  }
  return n;
}

size_t Decimator::process(const float* in, size_t n, float* out) noexcept {
  size_t done = 0;
  while (n > 0) {
    // buf_ keeps at most taps_ inputs between calls; the rest of it (less a phase's padding) is room.
    const size_t room = buf_.size() - static_cast<size_t>(fill_) - static_cast<size_t>(stride_);
    const size_t take = std::min(n, room);
    float* dst = buf_.data() + fill_;
    for (size_t i = 0; i < take; ++i) dst[i] = std::isfinite(in[i]) ? in[i] : 0.0f;  // NaN/Inf: silence, never a poisoned tap
    fill_ += static_cast<int64_t>(take);
    in_total_ += static_cast<int64_t>(take);
    in += take;
    n -= take;
    done += run(out + done);
  }
  out_total_ += static_cast<int64_t>(done);
  return done;
}

size_t Decimator::drain(float* out) noexcept {
  const int64_t want = (in_total_ * l_ + m_ - 1) / m_;  // outputs at instants inside the input
  const int64_t pad = std::min<int64_t>(taps_ / 2, static_cast<int64_t>(buf_.size()) - fill_ - stride_);
  std::fill(buf_.begin() + fill_, buf_.begin() + fill_ + pad, 0.0f);
  fill_ += pad;
  size_t n = 0;
  for (; out_total_ < want; ++out_total_, ++n) {
    const int64_t km = next_k_ * m_, i_k = km / l_;
    if (i_k + taps_ / 2 >= base_ + fill_) break;
    out[n] = dot(coef_ + static_cast<size_t>(km % l_) * stride_, buf_.data() + (i_k - taps_ / 2 + 1 - base_), stride_);
    ++next_k_;
  }
  return n;
}

std::vector<float> decimate(const std::vector<float>& in, int in_rate_hz, int out_rate_hz) {
  constexpr size_t kChunk = 1 << 16;
  Decimator d(in_rate_hz, out_rate_hz, kChunk);
  std::vector<float> out(d.max_out(in.size()) + d.max_out(0));
  size_t n = 0;
  for (size_t i = 0; i < in.size(); i += kChunk) n += d.process(in.data() + i, std::min(kChunk, in.size() - i), out.data() + n);
  n += d.drain(out.data() + n);
  out.resize(n);
  return out;
}

}  // namespace speechface::dsp
