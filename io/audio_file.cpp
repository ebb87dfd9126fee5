// speechface io: audio files (audio_file.h).
#include "audio_file.h"

#include <sndfile.h>
#include <soxr.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "atomic_file.h"
#include "dsp/decimator.h"
#include "platform.h"

namespace speechface::io {
namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw std::runtime_error(where + ": " + what); }

using platform::native_path;

constexpr float kMaxSample = 1000.0f;  // 60 dB over full scale

// One channel's samples cleaned and counted (a chunk: n < 2^31): NaN/Inf -> 0, clamped to
// +-kMaxSample, -0 -> +0; *n_nonfinite and *n_clipped (|v| >= 0.9999 once finite) advanced. On the
// bits, in integers: float compares may trap, so the compiler keeps their branches, and this
// branch-free form vectorises.
void clean_samples(const float* in, size_t n, float* out, int64_t* n_nonfinite, int64_t* n_clipped) {
  uint32_t max_bits, clip_bits;
  const float max_v = kMaxSample, clip_v = 0.9999f;
  std::memcpy(&max_bits, &max_v, 4);
  std::memcpy(&clip_bits, &clip_v, 4);
  int32_t bad = 0, clipped = 0;
  for (size_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, in + i, 4);
    const uint32_t mag = bits & 0x7fffffffu;  // |v|: ordered as the floats are
    const int finite = mag < 0x7f800000u;     // not NaN, not +-Inf
    bad += 1 - finite;
    clipped += finite & (mag >= clip_bits);
    const uint32_t clamped = mag > max_bits ? (bits & 0x80000000u) | max_bits : bits;
    const uint32_t o = finite & (mag != 0) ? clamped : 0u;
    std::memcpy(out + i, &o, 4);
  }
  *n_nonfinite += bad;
  *n_clipped += clipped;
}

}  // namespace

std::vector<float> resample(std::vector<float> in, double in_rate_hz, double out_rate_hz) {
  if (in_rate_hz == out_rate_hz || in.empty()) return in;
  const size_t out_len = static_cast<size_t>(std::llround(in.size() * out_rate_hz / in_rate_hz));
  std::vector<float> out(out_len + 16);
  size_t done = 0;
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
  soxr_error_t err = soxr_oneshot(in_rate_hz, out_rate_hz, 1, in.data(), in.size(), nullptr, out.data(), out.size(),
                                  &done, &io, &q, nullptr);
  if (err) throw std::runtime_error(std::string("soxr resampling failed: ") + err);
  out.resize(std::min(done, out_len));
  out.resize(out_len, 0.0f);
  return out;
}

MonoReader::MonoReader(const std::string& path) : path_(path) {
  if (!file_exists(path)) fail(path, "audio file not found");
  SF_INFO sfi;
  std::memset(&sfi, 0, sizeof sfi);
  sf_ = platform::open_sound_file(path, SFM_READ, &sfi);
  if (!sf_) fail(path, std::string("cannot read audio: ") + sf_strerror(nullptr));
  info_.source_rate_hz = sfi.samplerate;
  info_.source_channels = sfi.channels;
  info_.source_frames = sfi.frames;
  if (sfi.channels < 1 || sfi.channels > 256 || sfi.samplerate < 1000 || sfi.samplerate > 768000) {
    sf_close(static_cast<SNDFILE*>(sf_));
    sf_ = nullptr;
    fail(path, "audio has " + std::to_string(sfi.channels) + " channels at " + std::to_string(sfi.samplerate) +
                   " Hz: expected 1-256 channels at 1000-768000 Hz");
  }
  chunk_.resize(static_cast<size_t>(kChunkFrames) * sfi.channels);
}

MonoReader::~MonoReader() {
  if (sf_) sf_close(static_cast<SNDFILE*>(sf_));
}

size_t MonoReader::read(std::vector<float>& mono) {
  mono.clear();
  if (!sf_) return 0;
  auto* sf = static_cast<SNDFILE*>(sf_);
  const int channels = info_.source_channels;
  const sf_count_t n = sf_readf_float(sf, chunk_.data(), kChunkFrames);
  if (n <= 0) {  // the end: was it all there?
    const int sf_err = sf_error(sf);
    sf_close(sf);
    sf_ = nullptr;
    if (got_ < info_.source_frames && sf_err != SF_ERR_NO_ERROR)
      fail(path_, "audio truncated or unreadable after " + std::to_string(got_) + " of " +
                      std::to_string(info_.source_frames) + " frames");
    if (got_ <= 0) fail(path_, "audio has no samples");
    return 0;
  }
  got_ += n;
  mono.resize(static_cast<size_t>(n));
  // One sample, cleaned and counted (branch-free): NaN/Inf -> 0; float files may exceed full scale,
  // and values past +-kMaxSample are not audio (found by fuzz_audio: 1e30 samples overflowed the
  // resampler to Inf), so they are clamped.
  int64_t n_nonfinite = 0, n_clipped = 0;
  auto clean = [&](float v) {
    const bool finite = std::isfinite(v);
    n_nonfinite += !finite;
    v = finite ? v : 0.0f;
    n_clipped += std::fabs(v) >= 0.9999f;
    return std::clamp(v, -kMaxSample, kMaxSample);
  };
  if (channels == 1) {  // the mixdown below with one channel: acc / 1 is v, and 0.0 + -0 is +0
    clean_samples(chunk_.data(), static_cast<size_t>(n), mono.data(), &n_nonfinite, &n_clipped);
  } else {
    for (sf_count_t i = 0; i < n; ++i) {
      double acc = 0.0;
      for (int c = 0; c < channels; ++c) acc += clean(chunk_[static_cast<size_t>(i) * channels + c]);
      mono[static_cast<size_t>(i)] = static_cast<float>(acc / channels);
    }
  }
  info_.n_nonfinite += n_nonfinite;
  info_.n_clipped += n_clipped;
  return static_cast<size_t>(n);
}

std::vector<float> read_audio(const std::string& path, int out_rate_hz, AudioInfo* info_out) {
  MonoReader reader(path);
  std::vector<float> mono, chunk;
  mono.reserve(static_cast<size_t>(std::clamp<int64_t>(reader.info().source_frames, 0, int64_t{1} << 26)));  // a header may lie
  while (reader.read(chunk)) mono.insert(mono.end(), chunk.begin(), chunk.end());
  AudioInfo info = reader.info();
  const int rate = info.source_rate_hz;
  // Down to the analysis rate through the live stream's own decimator, so that a file read offline
  // gives the samples a stream of it gives; other conversions through soxr.
  auto out = out_rate_hz > 0 && dsp::Decimator::supports(rate, out_rate_hz)
                 ? dsp::decimate(mono, rate, out_rate_hz)
                 : resample(std::move(mono), rate, out_rate_hz > 0 ? out_rate_hz : rate);
  for (float& v : out)  // belt and braces: the resampler of clamped input stays finite
    if (!std::isfinite(v)) {
      ++info.n_nonfinite;
      v = 0.0f;
    }
  if (info_out) *info_out = info;
  return out;
}

void write_wav(const std::string& path, const std::vector<float>& samples, int rate_hz, bool float32) {
  AtomicFile file(path, AtomicFile::Mode::kPathOnly);
  SF_INFO sfi;
  std::memset(&sfi, 0, sizeof sfi);
  sfi.samplerate = rate_hz;
  sfi.channels = 1;
  sfi.format = SF_FORMAT_WAV | (float32 ? SF_FORMAT_FLOAT : SF_FORMAT_PCM_16);
  SNDFILE* sf = static_cast<SNDFILE*>(platform::open_sound_file(file.temp_path(), SFM_WRITE, &sfi));
  if (!sf) fail(path, std::string("cannot write audio: ") + sf_strerror(nullptr));
  const sf_count_t n = sf_writef_float(sf, samples.data(), static_cast<sf_count_t>(samples.size()));
  const int close_err = sf_close(sf);
  if (n != static_cast<sf_count_t>(samples.size()) || close_err != 0) fail(path, "write failed (disk full or not writable)");
  file.commit();
}

}  // namespace speechface::io
