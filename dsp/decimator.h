// speechface dsp: a polyphase FIR decimator from a microphone's rate to the analysis rate (48 or 44.1
// kHz to 16 kHz; any in > out whose ratio in lowest terms is M/L with L <= 160). Designed for the
// analysis band, not for listening: flat to 0.45 x out (7.2 kHz at 16 kHz), >= 80 dB down from 0.55 x
// out (8.8 kHz), so that what aliases lands above 7.2 kHz. One Kaiser-windowed sinc, L phases of K taps
// (K = 150 at 48 kHz against speexdsp quality 8's 480), each phase's taps summing to 1.
// Output sample k is the input at time k / out (the filter's delay of K/2 input samples is skipped, as
// offline), so the same input gives the same samples however it is chunked, streamed or whole.
// process() and drain() do not allocate; construction does (the phase table is shared by every
// decimator of the same rates).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace speechface::dsp {

class Decimator {
 public:
  static constexpr double kPassFraction = 0.45, kStopFraction = 0.55;  // of the output rate
  static constexpr double kStopbandDb = 80.0;
  static constexpr int kMaxPhases = 160;  // 44.1 -> 16 kHz: 160 / 441
  // Rates in Hz (integers): in > out, in / out in lowest terms M / L with L <= kMaxPhases.
  static bool supports(int in_rate_hz, int out_rate_hz) noexcept;
  // Throws std::invalid_argument naming the rates when !supports(). max_in bounds one process() call.
  Decimator(int in_rate_hz, int out_rate_hz, size_t max_in);
  // Appends the output samples n more input samples complete to out (room for max_out(n)); returns
  // how many. A non-finite input sample counts as 0.
  size_t process(const float* in, size_t n, float* out) noexcept;
  // End of input: the last outputs, up to ceil(inputs * L / M) in all (what a whole-file conversion
  // gives). Returns how many were written (room for max_out(0)).
  size_t drain(float* out) noexcept;
  size_t max_out(size_t n_in) const noexcept;
  double delay_s() const noexcept { return 0.5 * taps_ / in_rate_hz_; }  // input to output, streaming
  int taps_per_phase() const noexcept { return taps_; }
  int phases() const noexcept { return l_; }

 private:
  struct Table;
  static std::shared_ptr<const Table> table_for(int l, int m, int in_rate_hz, int out_rate_hz);
  size_t run(float* out) noexcept;  // every output whose taps are all in buf_

  std::shared_ptr<const Table> table_;
  const float* coef_ = nullptr;  // table_'s phases, stride_ floats each (zero padded past taps_)
  int l_ = 1, m_ = 1, taps_ = 0, stride_ = 0;
  double in_rate_hz_ = 1;
  std::vector<float> buf_;  // inputs base_ .. base_ + fill_ - 1
  int64_t base_ = 0, fill_ = 0;
  int64_t next_k_ = 0, in_total_ = 0, out_total_ = 0;
};

// A whole signal through one Decimator (what reading a file offline does): the same samples as the
// stream gives for the same input, ceil(size * out / in) of them.
std::vector<float> decimate(const std::vector<float>& in, int in_rate_hz, int out_rate_hz);

}  // namespace speechface::dsp
