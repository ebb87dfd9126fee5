// speechface io: files at the edge. Audio through libsndfile (any format it reads) mixed to mono
// and resampled to 16 kHz with soxr; trajectory CSVs; label files; corpus manifests; atomic output.
// Every error is a std::runtime_error whose message names the file (and line/column) and what was
// expected.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "models/model.h"
#include "models/trainer.h"
#include "models/trajectory.h"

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

// Reads any libsndfile format, mixes to mono, resamples to out_rate_hz (soxr, high quality; 0 = keep
// the file's rate, in info->source_rate_hz).
std::vector<float> read_audio(const std::string& path, int out_rate_hz, AudioInfo* info = nullptr);

// Offline resampling of a mono float buffer (soxr HQ).
std::vector<float> resample(std::vector<float> in, double in_rate_hz, double out_rate_hz);

// Writes mono float samples as a WAV (atomically): 16-bit PCM, or 32-bit float (bit-exact).
void write_wav(const std::string& path, const std::vector<float>& samples, int rate_hz, bool float32 = false);

// Header "time_s,<POINT>_<axis>,..."; an empty field (or nan) = not tracked. time_s strictly increasing,
// mean row rate at most kMaxTrajectoryRateHz.
inline constexpr double kMaxTrajectoryRateHz = 10000.0;
models::RawTrajectory read_trajectory_csv(const std::string& path);

// "start_s end_s label" per line, seconds, ascending, start < end.
models::Labels read_labels(const std::string& path);

struct ManifestRow {
  std::string utt, audio, trajectory, labels;  // paths resolved against the manifest's folder
  std::string manifest;
  int line = 0;
};
// Tab-separated, header "utt audio trajectory labels" (labels column may be empty or absent).
// need_trajectory = false (batch synthesis): the trajectory column may be absent or empty.
std::vector<ManifestRow> read_manifest(const std::string& path, bool need_trajectory = true);

// The one atomic-write helper: output goes to "<path>.tmp.<pid>" (registered for removal if a signal
// ends the process) and is renamed over path by commit(); removed if never committed. Bytes as given
// (no CRLF on Windows) in both kText and kBinary. kPathOnly: no
// stream is opened; another writer (libsndfile) writes temp_path() and closes it before commit().
class AtomicFile {
 public:
  enum class Mode { kText, kBinary, kPathOnly };
  explicit AtomicFile(std::string path, Mode mode = Mode::kText);  // throws naming the path
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  std::ostream& stream() { return out_; }
  const std::string& temp_path() const { return tmp_; }
  void commit();  // throws naming the path if the write or rename failed

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  Mode mode_;
  bool committed_ = false;
};

// Atomic, checksummed model file (models::serialize_model). Throws naming the path.
void save_model(const models::Model& model, const std::string& path);

bool file_exists(const std::string& path);
// A small text file (config), at most max_bytes; throws naming the path.
std::string read_text_file(const std::string& path, size_t max_bytes = 1 << 20);

}  // namespace speechface::io
