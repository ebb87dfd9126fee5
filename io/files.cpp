#include "files.h"
#include "temp_file.h"

#include <sndfile.h>
#include <soxr.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "platform.h"

namespace speechface::io {
namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw std::runtime_error(where + ": " + what); }

using platform::native_path;

std::string dirname_of(const std::string& path) {
  const std::u8string d = native_path(path).parent_path().u8string();
  return d.empty() ? "." : std::string(d.begin(), d.end());
}

std::string resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty() || p[0] == '/' || native_path(p).is_absolute()) return p;
  return base_dir + "/" + p;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

// Strict number parse: the whole field must be a finite number (or empty / nan -> NaN, *missing).
bool parse_number(const std::string& field, double* v, bool* missing) {
  const std::string f = trim(field);
  *missing = false;
  if (f.empty() || f == "nan" || f == "NaN" || f == "NAN") {
    *missing = true;
    *v = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  char* end = nullptr;
  errno = 0;
  *v = std::strtod(f.c_str(), &end);
  return end && *end == '\0' && errno == 0 && std::isfinite(*v);
}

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

bool file_exists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(native_path(path), ec);
}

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
  auto out = resample(std::move(mono), rate, out_rate_hz > 0 ? out_rate_hz : rate);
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

void save_model(const models::Model& model, const std::string& path) {
  const std::string bytes = models::serialize_model(model);
  AtomicFile file(path, AtomicFile::Mode::kBinary);
  file.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  file.commit();
}

models::RawTrajectory read_trajectory_csv(const std::string& path) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "trajectory file not found or unreadable");
  std::string line;
  if (!std::getline(in, line)) fail(path, "trajectory file is empty: expected a header 'time_s,<POINT>_<axis>,...'");
  auto header = split(line, ',');
  for (auto& h : header) h = trim(h);
  if (header.empty() || header[0] != "time_s")
    fail(path + ":1", "first column is '" + header[0] + "', expected 'time_s'");
  if (header.size() < 2) fail(path + ":1", "no point columns after time_s");
  models::RawTrajectory raw;
  raw.columns.assign(header.begin() + 1, header.end());
  for (size_t c = 0; c < raw.columns.size(); ++c) {
    if (raw.columns[c].empty()) fail(path + ":1", "column " + std::to_string(c + 2) + " has no name");
    for (size_t d = 0; d < c; ++d)
      if (raw.columns[d] == raw.columns[c]) fail(path + ":1", "column '" + raw.columns[c] + "' appears twice");
  }
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const auto fields = split(line, ',');
    if (fields.size() != header.size())
      fail(path + ":" + std::to_string(line_no),
           "has " + std::to_string(fields.size()) + " fields, expected " + std::to_string(header.size()) + " as in the header");
    double t;
    bool missing;
    if (!parse_number(fields[0], &t, &missing) || missing)
      fail(path + ":" + std::to_string(line_no), "time_s '" + trim(fields[0]) + "' is not a number");
    if (!raw.time_s.empty() && !(t > raw.time_s.back()))
      fail(path + ":" + std::to_string(line_no), "time_s " + trim(fields[0]) + " is not after the previous row's");
    raw.time_s.push_back(t);
    for (size_t c = 1; c < fields.size(); ++c) {
      double v;
      if (!parse_number(fields[c], &v, &missing))
        fail(path + ":" + std::to_string(line_no),
             "column '" + header[c] + "': expected a number or an empty field, got '" + trim(fields[c]) + "'");
      raw.values.push_back(v);
    }
  }
  if (raw.time_s.size() < 2) fail(path, "trajectory has fewer than 2 rows");
  // Point trackers run at 100-1000 Hz; a mean row rate far above that is a broken time column.
  const double rate_hz = static_cast<double>(raw.time_s.size() - 1) / (raw.time_s.back() - raw.time_s.front());
  if (!(rate_hz <= kMaxTrajectoryRateHz))
    fail(path, "time_s gives a mean rate of " + std::to_string(rate_hz) + " rows per second, above the " +
                   std::to_string(static_cast<int>(kMaxTrajectoryRateHz)) + " Hz limit: is time_s in seconds?");
  return raw;
}

models::Labels read_labels(const std::string& path) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "label file not found or unreadable");
  models::Labels labels;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    std::istringstream ss(line);
    std::string a, b, lab, extra;
    ss >> a >> b >> lab;
    const std::string where = path + ":" + std::to_string(line_no);
    double s, e;
    bool missing;
    if (lab.empty()) fail(where, "expected 'start_s end_s label'");
    if (!parse_number(a, &s, &missing) || missing || !parse_number(b, &e, &missing) || missing)
      fail(where, "start/end '" + a + " " + b + "' are not numbers (expected seconds)");
    if (s < 0 || !(e > s)) fail(where, "expected 0 <= start < end, got " + a + " " + b);
    if (!labels.end_s.empty() && s < labels.end_s.back() - 1e-6)
      fail(where, "label starts at " + a + " s, before the previous one ends");
    std::getline(ss, extra);
    labels.start_s.push_back(s);
    labels.end_s.push_back(e);
    labels.phone.push_back(lab);
  }
  if (labels.empty()) fail(path, "label file has no labels");
  return labels;
}

std::vector<ManifestRow> read_manifest(const std::string& path, bool need_trajectory) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "manifest not found or unreadable");
  std::string line;
  if (!std::getline(in, line)) fail(path, "manifest is empty: expected a header 'utt<TAB>audio<TAB>trajectory<TAB>labels'");
  auto header = split(line, '\t');
  for (auto& h : header) h = trim(h);
  auto col = [&](const std::string& name) -> int {
    for (size_t i = 0; i < header.size(); ++i) if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int c_utt = col("utt"), c_audio = col("audio"), c_traj = col("trajectory"), c_lab = col("labels");
  if (c_utt < 0 || c_audio < 0 || (need_trajectory && c_traj < 0))
    fail(path + ":1", need_trajectory ? "header must have tab-separated columns utt, audio, trajectory (and labels)"
                                      : "header must have tab-separated columns utt, audio (and trajectory, labels)");
  const std::string base = dirname_of(path);
  std::vector<ManifestRow> rows;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    auto f = split(line, '\t');
    const std::string where = path + ":" + std::to_string(line_no);
    const int need = std::max({c_utt, c_audio, need_trajectory ? c_traj : 0}) + 1;
    if (static_cast<int>(f.size()) < need)
      fail(where, "has " + std::to_string(f.size()) + " tab-separated fields, expected at least " + std::to_string(need));
    ManifestRow r;
    r.manifest = path;
    r.line = line_no;
    r.utt = trim(f[c_utt]);
    r.audio = resolve(base, trim(f[c_audio]));
    if (c_traj >= 0 && c_traj < static_cast<int>(f.size()) && !trim(f[c_traj]).empty()) r.trajectory = resolve(base, trim(f[c_traj]));
    if (c_lab >= 0 && c_lab < static_cast<int>(f.size()) && !trim(f[c_lab]).empty()) r.labels = resolve(base, trim(f[c_lab]));
    if (r.utt.empty() || trim(f[c_audio]).empty() || (need_trajectory && r.trajectory.empty()))
      fail(where, need_trajectory ? "empty utt, audio or trajectory field" : "empty utt or audio field");
    if (r.utt.find('/') != std::string::npos || r.utt == "." || r.utt == "..") fail(where, "utt '" + r.utt + "' is not a plain name");
    for (const auto* p : {&r.audio, &r.trajectory, &r.labels})
      if (!p->empty() && !file_exists(*p)) fail(where, "points to '" + *p + "', which does not exist");
    rows.push_back(r);
  }
  if (rows.empty()) fail(path, "manifest lists no utterances");
  return rows;
}

AtomicFile::AtomicFile(std::string path, Mode mode) : path_(std::move(path)), tmp_(temp_path_for(path_)), mode_(mode) {
  register_temp_file(tmp_);
  if (mode_ == Mode::kPathOnly) return;
  out_.open(native_path(tmp_), std::ios::binary | std::ios::trunc);  // text too: "\n" on every OS, as on Linux
  if (!out_) {
    unregister_temp_file(tmp_);  // the destructor does not run for a throwing constructor
    fail(path_, "cannot open for writing");
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(native_path(tmp_), ec);
  }
  unregister_temp_file(tmp_);
}

void AtomicFile::commit() {
  bool ok = true;
  if (mode_ != Mode::kPathOnly) {
    out_.flush();
    ok = static_cast<bool>(out_);
    out_.close();
  }
  std::error_code ec;  // std::filesystem's rename replaces an existing file on Windows too
  if (ok) std::filesystem::rename(native_path(tmp_), native_path(path_), ec);
  if (!ok || ec) {
    std::filesystem::remove(native_path(tmp_), ec);
    committed_ = true;
    fail(path_, "write failed (disk full or not writable)");
  }
  committed_ = true;
}

std::string read_text_file(const std::string& path, size_t max_bytes) {
  std::ifstream in(native_path(path), std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  std::string s;
  char buf[4096];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    s.append(buf, static_cast<size_t>(in.gcount()));
    if (s.size() > max_bytes) throw std::runtime_error(path + ": larger than " + std::to_string(max_bytes) + " bytes");
  }
  if (in.bad()) throw std::runtime_error(path + ": read failed");
  return s;
}

}  // namespace speechface::io
