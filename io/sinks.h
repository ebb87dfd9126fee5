// speechface io: where live face frames go. CSV (the same columns as `speechface synth`), JSON
// lines, UDP datagrams (one JSON object each) and OSC over UDP (liblo). Sinks run on the sink
// thread, never on the audio or analysis thread.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

namespace speechface::io {

inline constexpr int kMaxFramePcs = 64;
inline constexpr int kMaxFrameDims = 192;

// One 60 Hz pose. Fixed size: lives in a lock-free queue without allocation.
struct FaceFrame {
  int64_t index = 0;            // pose index n
  double pose_time_s = 0;       // n / 60: the time of the pose this frame describes
  double capture_time_s = 0;    // steady clock when the newest audio sample it used was captured
  double pose_capture_time_s = 0;  // steady clock when the audio at the pose's own time was captured
  double emit_time_s = 0;       // steady clock when the sink took it
  double ready_time_s = 0;      // steady clock when the audio block that completed the frame arrived
  bool speech = false;          // frame energy above the speech threshold
  double energy_db = 0;
  double aperture_mm = 0;       // UL - LL on the vertical axis (NaN if the model lacks them)
  int n_pcs = 0, n_dims = 0;
  double pcs[kMaxFramePcs];
  double points[kMaxFrameDims];
};

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void begin(const std::vector<std::string>& point_columns, int n_pcs) = 0;
  // Returns false when the sink can no longer take frames (closed pipe, ...); error() says why.
  virtual bool write(const FaceFrame& frame) = 0;
  virtual bool finish() = 0;  // flush / commit; false on failure
  virtual std::string error() const = 0;
  virtual std::string description() const = 0;
};

// spec: "csv" | "jsonl" (stdout, or out_path if given) | "udp://host:port" | "osc://host:port".
// A file output is written atomically (temporary file renamed at finish()).
std::unique_ptr<FrameSink> make_sink(const std::string& spec, const std::string& out_path);

// Formatting shared with `synth` so that live and offline CSVs are byte-identical.
std::string format_number(double v, const char* fmt = "%.6g");
std::string csv_header(const std::vector<std::string>& point_columns, int n_pcs);
std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims);

}  // namespace speechface::io
