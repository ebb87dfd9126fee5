// dsp::Decimator against references that do not share its code: the exact value of a sine at each
// output instant (passband gain, ripple and delay), the input's power (stopband), soxr's offline
// conversion of real speech, and itself streamed in random chunks (bit for bit).
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <vector>

#include "dsp/decimator.h"
#include "io/files.h"

namespace {

using speechface::dsp::Decimator;

std::vector<float> tone(double f_hz, double rate_hz, double seconds) {
  std::vector<float> x(static_cast<size_t>(seconds * rate_hz));
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * f_hz * i / rate_hz));
  return x;
}

// Least squares y[k] ~ a sin(w k) + b cos(w k) over the middle of y (away from the zero padding).
void fit(const std::vector<float>& y, double w, double* gain, double* phase) {
  double ss = 0, cc = 0, sc = 0, ys = 0, yc = 0;
  for (size_t k = y.size() / 8; k < y.size() - y.size() / 8; ++k) {
    const double s = std::sin(w * k), c = std::cos(w * k);
    ss += s * s, cc += c * c, sc += s * c, ys += y[k] * s, yc += y[k] * c;
  }
  const double det = ss * cc - sc * sc, a = (ys * cc - yc * sc) / det, b = (yc * ss - ys * sc) / det;
  *gain = std::hypot(a, b) / 0.5;
  *phase = std::atan2(b, a);
}

double rms_db(const std::vector<float>& y, size_t from, size_t to) {
  double e = 0;
  for (size_t k = from; k < to; ++k) e += static_cast<double>(y[k]) * y[k];
  return 10 * std::log10(e / (to - from) + 1e-30);
}

}  // namespace

TEST(Decimator, TakesTheMicrophoneRates) {
  for (int in : {32000, 44100, 48000, 88200, 96000}) EXPECT_TRUE(Decimator::supports(in, 16000)) << in;
  EXPECT_FALSE(Decimator::supports(16000, 16000));
  EXPECT_FALSE(Decimator::supports(8000, 16000)) << "up-sampling is speexdsp's";
  EXPECT_FALSE(Decimator::supports(22050, 16000)) << "320 phases";
  EXPECT_FALSE(Decimator::supports(0, 16000));
  EXPECT_THROW(Decimator(22050, 16000, 512), std::invalid_argument);
  EXPECT_EQ(Decimator(48000, 16000, 512).phases(), 1);
  EXPECT_EQ(Decimator(44100, 16000, 512).phases(), 160);
}

// Flat to 7.2 kHz (ripple within +-0.002 dB), zero phase at the output's instants (the filter's delay
// is skipped: within 0.2 us at every frequency), and the delay a stream sees at most 1.7 ms (speexdsp
// quality 8: 5.1 ms).
TEST(Decimator, PassbandIsFlatAndAligned) {
  for (int rate : {48000, 44100}) {
    Decimator d(rate, 16000, 512);
    EXPECT_LT(d.delay_s(), 0.0017) << rate;
    EXPECT_DOUBLE_EQ(d.delay_s(), 0.5 * d.taps_per_phase() / rate);
    double worst_db = 0, worst_us = 0;
    for (double f = 50; f <= 7200; f += 193) {
      const auto y = speechface::dsp::decimate(tone(f, rate, 0.5), rate, 16000);
      double g, ph;
      fit(y, 2 * M_PI * f / 16000, &g, &ph);
      worst_db = std::max(worst_db, std::abs(20 * std::log10(g)));
      worst_us = std::max(worst_us, std::abs(ph / (2 * M_PI * f)) * 1e6);
    }
    std::cerr << rate << " Hz: " << d.taps_per_phase() << " taps a phase, delay " << 1000 * d.delay_s()
              << " ms, passband ripple " << worst_db << " dB, phase error " << worst_us << " us\n";
    EXPECT_LT(worst_db, 0.002) << rate;
    EXPECT_LT(worst_us, 0.2) << rate;
  }
}

// From 8.8 kHz to the input's Nyquist, a tone's output (aliased wherever it lands) at least 79 dB
// below it (the design's 80 dB, float coefficients); at the output's Nyquist, half way down.
TEST(Decimator, StopbandIsEightyDecibelsDown) {
  for (int rate : {48000, 44100}) {
    double worst = -300;
    for (double f = 8800; f < rate / 2.0; f += 211) {
      const auto y = speechface::dsp::decimate(tone(f, rate, 0.25), rate, 16000);
      worst = std::max(worst, rms_db(y, 200, y.size() - 200) - 20 * std::log10(0.5 / std::sqrt(2.0)));
    }
    std::cerr << rate << " Hz: stopband (8.8 kHz up) at most " << worst << " dB\n";
    EXPECT_LT(worst, -79.0) << rate;
    double g, ph;
    fit(speechface::dsp::decimate(tone(7990, rate, 0.5), rate, 16000), 2 * M_PI * 7990 / 16000, &g, &ph);
    EXPECT_NEAR(20 * std::log10(g), -6.0, 1.5) << rate << ": the transition is centred on 8 kHz";
  }
}

// Real speech, band-limited to 6 kHz and brought to 44.1 / 48 kHz by soxr: our decimation and soxr's
// back to 16 kHz agree to -80 dB of the signal (both are near exact in that band: -87 and -92 dB; one
// input sample of misalignment at 48 kHz alone gives about -24 dB). Streamed in random chunks, bit for bit the whole-signal result.
TEST(Decimator, MatchesSoxrOnSpeechAndIgnoresChunking) {
  const std::string wav = std::string(SPEECHFACE_DATA_DIR) + "/stem-e2va/audio/CXYFNE11.wav";
  ASSERT_TRUE(speechface::io::file_exists(wav)) << wav;
  const auto x16 = speechface::io::resample(speechface::io::resample(speechface::io::read_audio(wav, 16000), 16000, 12000), 12000, 16000);
  for (int rate : {48000, 44100}) {
    const auto x = speechface::io::resample(x16, 16000, rate);
    const auto ours = speechface::dsp::decimate(x, rate, 16000), ref = speechface::io::resample(x, rate, 16000);
    EXPECT_EQ(ours.size(), (x.size() * 16000 + rate - 1) / rate);
    double err = 0, sig = 0;
    for (size_t i = 200; i + 200 < std::min(ours.size(), ref.size()); ++i) {
      err += (ours[i] - ref[i]) * (ours[i] - ref[i]);
      sig += ref[i] * ref[i];
    }
    const double db = 10 * std::log10(err / sig);
    std::cerr << rate << " Hz: decimator vs soxr on speech below 6 kHz " << db << " dB\n";
    EXPECT_LT(db, -80.0) << rate;

    Decimator d(rate, 16000, 700);
    std::vector<float> streamed, out(d.max_out(700));
    std::mt19937 rng(7);
    for (size_t i = 0; i < x.size();) {
      const size_t k = std::min<size_t>(1 + rng() % 700, x.size() - i);
      const size_t n = d.process(x.data() + i, k, out.data());
      // A stream's output k waits only for its last tap: k / out + delay of input.
      streamed.insert(streamed.end(), out.begin(), out.begin() + static_cast<long>(n));
      i += k;
      const double due = (static_cast<double>(i) - 1 - d.taps_per_phase() / 2) * 16000 / rate;
      EXPECT_NEAR(static_cast<double>(streamed.size()), std::floor(due) + 1, 1.0) << rate << " Hz after " << i;
    }
    out.resize(d.max_out(0));
    streamed.insert(streamed.end(), out.begin(), out.begin() + static_cast<long>(d.drain(out.data())));
    ASSERT_EQ(streamed.size(), ours.size()) << rate;
    for (size_t i = 0; i < ours.size(); ++i) ASSERT_EQ(streamed[i], ours[i]) << rate << " Hz sample " << i;
  }
}

TEST(Decimator, NonFiniteInputIsSilence) {
  Decimator d(48000, 16000, 512);
  std::vector<float> x(512, 0.25f), out(d.max_out(512));
  x[100] = NAN;
  x[200] = INFINITY;
  size_t n = 0;
  for (int b = 0; b < 8; ++b) {
    const size_t k = d.process(x.data(), x.size(), out.data());
    for (size_t i = 0; i < k; ++i) ASSERT_TRUE(std::isfinite(out[i])) << b << " " << i;
    n += k;
  }
  EXPECT_GT(n, 1300u);
}
