// speechface io: audio files through libsndfile (any format it reads), mixed to mono and resampled
// with soxr; WAV out. Every error is a std::runtime_error whose message names the file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace speechface::io {

struct AudioInfo {
  int source_rate_hz = 0;
  int source_channels = 0;
  int64_t source_frames = 0;
  int64_t n_nonfinite = 0;  // NaN/Inf samples (float files): replaced by 0
  int64_t n_clipped = 0;    // samples at or beyond full scale
};

// An audio file decoded a chunk at a time, mixed to mono (NaN/Inf -> 0, clamped to +-1000). The
// constructor opens and checks the file; read() returns the next chunk (at most kChunkFrames), and 0
// at the end, where a truncated or unreadable file throws. Errors name the file.
class MonoReader {
 public:
  static constexpr int64_t kChunkFrames = 16384;
  explicit MonoReader(const std::string& path);
  ~MonoReader();
  MonoReader(const MonoReader&) = delete;
  MonoReader& operator=(const MonoReader&) = delete;
  const AudioInfo& info() const { return info_; }  // the counts so far
  size_t read(std::vector<float>& mono);

 private:
  std::string path_;
  void* sf_ = nullptr;  // SNDFILE*
  AudioInfo info_;
  int64_t got_ = 0;
  std::vector<float> chunk_;
};

// Reads any libsndfile format, mixes to mono, resamples to out_rate_hz (down to it by dsp::Decimator
// where it takes the ratio, as a live stream does; else soxr, high quality; 0 = keep the file's rate,
// in info->source_rate_hz).
std::vector<float> read_audio(const std::string& path, int out_rate_hz, AudioInfo* info = nullptr);

// Offline resampling of a mono float buffer (soxr HQ).
std::vector<float> resample(std::vector<float> in, double in_rate_hz, double out_rate_hz);

// Writes mono float samples as a WAV (atomically): 16-bit PCM, or 32-bit float (bit-exact).
void write_wav(const std::string& path, const std::vector<float>& samples, int rate_hz, bool float32 = false);

}  // namespace speechface::io
