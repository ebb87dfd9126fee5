// io::MonoReader: a float file's samples come out cleaned (NaN/Inf -> 0, clamped to +-1000, -0 -> +0)
// and counted, the same way for a mono file (its own fast loop) and a stereo one (the mixdown).
#include <gtest/gtest.h>
#include <sndfile.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "io/files.h"

namespace {
using namespace speechface;

std::string tmp_path(const std::string& name) { return ::testing::TempDir() + "audio_io_" + name; }

void write_float_wav(const std::string& path, const std::vector<float>& frames, int channels) {
  SF_INFO info{};
  info.samplerate = 16000;
  info.channels = channels;
  info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  ASSERT_NE(f, nullptr) << sf_strerror(nullptr);
  ASSERT_EQ(sf_write_float(f, frames.data(), static_cast<sf_count_t>(frames.size())), static_cast<sf_count_t>(frames.size()));
  sf_close(f);
}

std::vector<float> read_all(const std::string& path, io::AudioInfo* info) {
  io::MonoReader reader(path);
  std::vector<float> out, chunk;
  while (reader.read(chunk)) out.insert(out.end(), chunk.begin(), chunk.end());
  *info = reader.info();
  return out;
}

TEST(AudioIo, MonoAndStereoFloatFilesAreCleanedAndCountedAlike) {
  // Longer than two of the reader's chunks, with the odd values in each.
  const size_t n = 2 * io::MonoReader::kChunkFrames + 5000;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  std::vector<float> x(n);
  int64_t want_nonfinite = 0, want_clipped = 0;
  std::vector<float> want(n);
  for (size_t i = 0; i < n; ++i) {
    const float odd[] = {nan, inf, -inf, -0.0f, 1e30f, -3e38f, 0.99995f, -1.0f, 0.9998f};
    x[i] = i % 53 == 0 ? odd[(i / 53) % 9] : 0.5f * std::sin(0.01f * static_cast<float>(i));
    const float v = x[i];
    const bool finite = std::isfinite(v);
    want_nonfinite += !finite;
    want_clipped += finite && std::fabs(v) >= 0.9999f;
    want[i] = !finite ? 0.0f : v > 1000.0f ? 1000.0f : v < -1000.0f ? -1000.0f : v == 0.0f ? 0.0f : v;
  }
  const std::string mono = tmp_path("mono.wav"), stereo = tmp_path("stereo.wav");
  write_float_wav(mono, x, 1);
  std::vector<float> xx(2 * n);
  for (size_t i = 0; i < n; ++i) xx[2 * i] = xx[2 * i + 1] = x[i];
  write_float_wav(stereo, xx, 2);

  io::AudioInfo mi, si;
  const auto m = read_all(mono, &mi), s = read_all(stereo, &si);
  ASSERT_EQ(m.size(), n);
  ASSERT_EQ(s.size(), n);
  EXPECT_EQ(mi.n_nonfinite, want_nonfinite);
  EXPECT_EQ(mi.n_clipped, want_clipped);
  EXPECT_EQ(si.n_nonfinite, 2 * want_nonfinite);  // per channel sample
  EXPECT_EQ(si.n_clipped, 2 * want_clipped);
  int bad = 0;
  for (size_t i = 0; i < n; ++i) {
    // Bit for bit (a -0 would compare equal to +0, so the sign is checked too).
    const bool ok = m[i] == want[i] && s[i] == want[i] && !std::signbit(m[i]) == !std::signbit(want[i]) &&
                    !std::signbit(s[i]) == !std::signbit(want[i]);
    if (!ok && ++bad <= 5) ADD_FAILURE() << "sample " << i << ": file " << x[i] << " -> mono " << m[i] << ", stereo " << s[i] << ", want " << want[i];
  }
  EXPECT_EQ(bad, 0);
  std::remove(mono.c_str());
  std::remove(stereo.c_str());
}

}  // namespace
